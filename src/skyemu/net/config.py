"""The scenario's ``network`` section (pydantic v2): radios, propagation, association, apps, emulation.

Keys are camelCase like the rest of the file format; units are SI / dB / dBm, angles in degrees. Every key
has a default, so ``"network": {}`` is a simulated network with Mininet-WiFi's radio defaults (14 dBm, 5 dBi,
channel 1, 802.11g, noise floor -91 dBm, CCA -90 dBm) and its default propagation (log-distance, exponent 3).

Radios: ``radio`` is the default of every vehicle, ``groups.<group>`` overrides it per player group (only
the keys given); ``baseStationRadio`` is the default of every base station, ``baseStations.<name>``
overrides it per station (``world.baseStations``). Cross-field rules (groups and stations that exist, a
network tick not above the physics rate, emulated nodes and subnet) live with the other scenario rules in
:mod:`skyemu.scenario.checks_network`.

Imports pydantic, the standard library and the channel library's constants (pure NumPy) only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from skyemu.net.propagation import AIR_TO_GROUND_ENVIRONMENTS, PROPAGATION_MODELS
from skyemu.net.radio import DEFAULT_CCA_DBM, DEFAULT_NOISE_DBM, MODES

if TYPE_CHECKING:
    from skyemu.net.propagation import PropagationConfig
    from skyemu.net.radio import Radio

PosF = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
_MININET_MODELS = ("friis", "logDistance", "logNormalShadowing", "ITU", "twoRayGround")


class _Strict(BaseModel):
    model_config = ConfigDict(
        extra="forbid", validate_assignment=True, populate_by_name=True, allow_inf_nan=False
    )


class RadioConfig(_Strict):
    """Radio of a node: tx power (dBm), antenna gain (dBi, tx and rx), antenna height above the node (m),
    802.11 channel or an explicit ``frequency`` (GHz, wins over the channel), 802.11 ``mode`` (rate set
    b/g/a/n), receiver noise floor and CCA threshold (dBm)."""

    txPower: Annotated[float, Field(ge=-30, le=40)] = 14.0
    antennaGain: Annotated[float, Field(ge=-20, le=40)] = 5.0
    heightOffset: Annotated[float, Field(ge=-100, le=1000)] = 0.0  # m
    channel: Annotated[int, Field(ge=1, le=177)] = 1
    frequency: Annotated[float, Field(gt=0.1, le=100)] | None = None  # GHz
    mode: Literal["b", "g", "a", "n"] = "g"
    noiseFloor: Annotated[float, Field(ge=-130, le=-30)] = DEFAULT_NOISE_DBM
    cca: Annotated[float, Field(ge=-130, le=-30)] = DEFAULT_CCA_DBM

    @model_validator(mode="after")
    def _channel_exists(self) -> RadioConfig:
        if self.frequency is None:
            ch = self.channel
            if not (1 <= ch <= 14 or 32 <= ch <= 177):
                raise ValueError(f"802.11 channel {ch} does not exist (1-14 at 2.4 GHz, 32-177 at 5 GHz)")
            if self.mode == "a" and ch <= 14:
                raise ValueError(f"802.11a is a 5 GHz mode; channel {ch} is 2.4 GHz (use e.g. 36)")
            if self.mode in ("b", "g") and ch > 14:
                raise ValueError(f"802.11{self.mode} is a 2.4 GHz mode; channel {ch} is 5 GHz (use 1-14)")
        return self

    def freq_hz(self) -> float:
        """Carrier frequency (Hz)."""
        if self.frequency is not None:
            return self.frequency * 1e9
        ch = self.channel
        mhz = (2484.0 if ch == 14 else 2407.0 + 5.0 * ch) if ch <= 14 else 5000.0 + 5.0 * ch
        return mhz * 1e6

    def merged(self, override: RadioConfig | None) -> RadioConfig:
        """This radio with the keys ``override`` sets explicitly replaced."""
        if override is None:
            return self
        return self.model_copy(update={k: getattr(override, k) for k in override.model_fields_set})


class PropagationSection(_Strict):
    """Propagation model (Mininet-WiFi spelling, plus ``airToGround``) and its parameters.

    ``exp``, ``refDistance`` (m), ``refLoss`` (dB, null = Friis at refDistance), ``systemLoss`` (linear),
    ``minDistance`` (m): log-distance family / Friis. ``shadowingSigma`` (dB) and ``decorrelation`` (m):
    the spatially correlated log-normal shadowing field, always on for ``logNormalShadowing``, on for the
    other models when ``shadowing`` is true. ITU: ``nFloors``, ``floorLoss``, ``powerLossCoeff``,
    ``ituContinuous``. twoRayGround: ``minHeight``. airToGround: ``environment``. Buildings: with
    ``buildings`` true a blocked link gets the model's NLoS branch (airToGround) or ``nlosExtraLoss`` plus
    ``wallLoss`` dB per wall crossed.
    """

    model: str = "logDistance"
    exp: Annotated[float, Field(ge=1, le=10)] = 3.0  # path-loss exponent (real: 1.6 to 6)
    refDistance: Annotated[float, Field(ge=0.01, le=1000)] = 1.0
    refLoss: Annotated[float, Field(ge=-50, le=200)] | None = None
    systemLoss: Annotated[float, Field(ge=1, le=1e6)] = 1.0
    minDistance: Annotated[float, Field(ge=0.001, le=1000)] = 0.1
    shadowing: bool | None = None
    shadowingSigma: Annotated[float, Field(ge=0, le=30)] = 2.0
    decorrelation: Annotated[float, Field(ge=0.1, le=1e5)] = 50.0
    nFloors: Annotated[int, Field(ge=0, le=200)] = 0
    floorLoss: Annotated[float, Field(ge=0, le=100)] = 0.0
    powerLossCoeff: Annotated[float, Field(ge=0, le=100)] = 0.0
    ituContinuous: bool = False
    minHeight: Annotated[float, Field(ge=0.01, le=1000)] = 1.0
    environment: str = "urban"
    buildings: bool = True
    nlosExtraLoss: Annotated[float, Field(ge=0, le=200)] = 0.0
    wallLoss: Annotated[float, Field(ge=0, le=100)] = 10.0

    @model_validator(mode="after")
    def _known(self) -> PropagationSection:
        if self.model not in PROPAGATION_MODELS:
            raise ValueError(
                f"unknown propagation model '{self.model}'; known: {', '.join(PROPAGATION_MODELS)}"
            )
        key = self.environment.lower().replace("_", "-")
        if self.model == "airToGround" and key not in AIR_TO_GROUND_ENVIRONMENTS and key != "denseurban":
            raise ValueError(
                f"unknown airToGround environment '{self.environment}'; known: "
                f"{', '.join(AIR_TO_GROUND_ENVIRONMENTS)}"
            )
        return self

    def uses_shadowing(self) -> bool:
        """Whether the run keeps a shadowing field."""
        return self.model == "logNormalShadowing" or bool(self.shadowing)

    def to_config(self) -> PropagationConfig:
        """The channel library's :class:`~skyemu.net.propagation.PropagationConfig`."""
        from skyemu.net.propagation import PropagationConfig

        return PropagationConfig(
            model=self.model,
            exp=self.exp,
            ref_distance_m=self.refDistance,
            ref_loss_db=self.refLoss,
            system_loss=self.systemLoss,
            min_distance_m=self.minDistance,
            sigma_db=self.shadowingSigma,
            decorrelation_m=self.decorrelation,
            n_floors=self.nFloors,
            floor_loss_db=self.floorLoss,
            power_loss_coeff=self.powerLossCoeff,
            itu_continuous=self.ituContinuous,
            min_height_m=self.minHeight,
            environment=self.environment,
            nlos_extra_db=self.nlosExtraLoss,
            wall_loss_db=self.wallLoss,
        )


class Association(_Strict):
    """Association to base stations: join the best station with RSSI >= ``threshold`` (dBm); stay while
    the serving RSSI >= threshold - ``hysteresis`` (dB); hand over to a station ``hysteresis`` dB stronger
    after ``minDwell`` s with the current one."""

    threshold: Annotated[float, Field(ge=-130, le=0)] = DEFAULT_CCA_DBM
    hysteresis: Annotated[float, Field(ge=0, le=60)] = 3.0
    minDwell: Annotated[float, Field(ge=0, le=3600)] = 1.0


class Mac(_Strict):
    """MAC and forwarding: ``retryLimit`` attempts per unicast frame (802.11 short retry limit 7),
    ``backoff`` random (drawn) or mean, ``backhaulLatency`` (s) of the wired link between base stations,
    ``headerBytes`` added to every payload (IP + UDP + 802.11 header / FCS / LLC), ``queueLimit`` frames per
    transmitter, ``captureThreshold`` (dB): the SINR a receiver needs to decode a frame overlapped by a
    transmission it senses (:mod:`skyemu.net.access`)."""

    retryLimit: Annotated[int, Field(ge=1, le=32)] = 7
    backoff: Literal["random", "mean"] = "random"
    backhaulLatency: Annotated[float, Field(ge=0, le=10)] = 0.001
    headerBytes: Annotated[int, Field(ge=0, le=256)] = 64
    queueLimit: Annotated[int, Field(ge=1, le=10**6)] = 1000  # frames waiting per transmitter before drops
    captureThreshold: Annotated[float, Field(ge=-20, le=60)] = 10.0  # dB SINR to survive an overlap


class Missions(_Strict):
    """Mission delivery from the logistics centre: retransmit every ``ackTimeout`` s until acknowledged,
    at most ``maxAttempts`` times (then the mission is reported undeliverable)."""

    ackTimeout: Annotated[float, Field(ge=0.001, le=3600)] = 1.0
    maxAttempts: Annotated[int, Field(ge=1, le=10**6)] = 60


class EmuApp(_Strict):
    """A command started inside a node's namespace at run start (``node``: vehicle or station name) — only
    with ``skyemu run --allow-apps`` (or ``--network emu``), as ``user`` (name or uid; default ``nobody``,
    ``"root"`` only when asked; see ``docs/emulation.md``)."""

    node: Annotated[str, Field(min_length=1)]
    cmd: Annotated[list[str], Field(min_length=1)]
    user: (
        Annotated[str, Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9_.][A-Za-z0-9_.-]*$")] | None
    ) = None


class EmuLimits(_Strict):
    """cgroup v2 limits of the processes started in a node: ``cpu`` (cores), ``memoryMb`` (MiB)."""

    cpu: Annotated[float, Field(gt=0, le=1024)] | None = None
    memoryMb: Annotated[float, Field(gt=0, le=1e7)] | None = None


class Emulation(_Strict):
    """The emulated mode (``mode: "emu"``, see ``docs/emulation.md``): ``subnet`` of the ``wlan0``
    addresses (base stations first), ``pcap`` (write ``medium.pcap``: ``true`` / ``"delivered"`` every
    received copy, ``"attempts"`` every transmission attempt per receiver with its outcome), ``apps``
    (commands started in nodes), ``groups`` (per player group or base-station name: cgroup ``cpu`` /
    ``memoryMb`` limits), ``uplink`` (routed veth from the centre base station to the host, ``10.254.0.1``
    host side)."""

    subnet: str = "10.0.0.0/16"
    pcap: bool | Literal["delivered", "attempts"] = False
    apps: list[EmuApp] = Field(default_factory=list)
    groups: dict[str, EmuLimits] = Field(default_factory=dict)
    uplink: bool = False

    @model_validator(mode="after")
    def _subnet_ok(self) -> Emulation:
        import ipaddress

        try:
            net = ipaddress.ip_network(self.subnet)
        except ValueError as e:
            raise ValueError(f"subnet {self.subnet!r} is not an IP network ({e}); e.g. 10.0.0.0/16") from None
        if net.version != 4 or net.prefixlen > 30:
            raise ValueError(f"subnet {self.subnet!r} must be IPv4 with a prefix of /30 or shorter")
        return self


class Network(_Strict):
    """The ``network`` section.

    ``mode``: ``off``, ``sim`` (discrete events in simulation time, the default) or ``emu`` (real Linux
    stacks in network namespaces, root; ``docs/emulation.md``); ``skyemu run --network`` overrides it.
    ``compat: "mininet-wifi"`` reproduces
    Mininet-WiFi's integer-truncated RSSI and coverage range (no buildings, no shadowing). ``tickRate``
    (Hz): link-table and association updates. ``statusInterval`` (s): periodic drone status reports.
    ``centre``: base station hosting the logistics centre (default: the first one). ``adhoc``: drones may
    send directly to each other. ``rssiLogInterval`` (s): period of ``rssi/<node>_rssi.csv`` rows.
    """

    mode: Literal["off", "sim", "emu"] = "sim"
    compat: Literal["mininet-wifi"] | None = None
    tickRate: Annotated[float, Field(ge=0.01, le=1e4)] = 20.0
    radio: RadioConfig = Field(default_factory=RadioConfig)
    groups: dict[str, RadioConfig] = Field(default_factory=dict)
    baseStationRadio: RadioConfig = Field(default_factory=RadioConfig)
    baseStations: dict[str, RadioConfig] = Field(default_factory=dict)
    propagation: PropagationSection = Field(default_factory=PropagationSection)
    association: Association = Field(default_factory=Association)
    mac: Mac = Field(default_factory=Mac)
    statusInterval: Annotated[float, Field(ge=0.01, le=1e7)] = 5.0
    missions: Missions = Field(default_factory=Missions)
    centre: str | None = None
    adhoc: bool = True
    rssiLogInterval: Annotated[float, Field(ge=0.01, le=1e7)] = 1.0
    emulation: Emulation = Field(default_factory=Emulation)

    @model_validator(mode="after")
    def _rules(self) -> Network:
        if self.compat == "mininet-wifi" and self.propagation.model not in _MININET_MODELS:
            raise ValueError(
                f"compat 'mininet-wifi' supports the models {', '.join(_MININET_MODELS)}, "
                f"not '{self.propagation.model}'"
            )
        return self

    def vehicle_radio(self, group: str) -> RadioConfig:
        """Radio of a vehicle of player group ``group``."""
        return self.radio.merged(self.groups.get(group))

    def station_radio(self, name: str) -> RadioConfig:
        """Radio of base station ``name``."""
        return self.baseStationRadio.merged(self.baseStations.get(name))


def radio_set(configs: list[RadioConfig]) -> Radio:
    """A channel-library :class:`~skyemu.net.radio.Radio` of len(configs) nodes (802.11 mode: the first's)."""
    import numpy as np

    from skyemu.net.radio import Radio

    mode = configs[0].mode if configs else "g"
    return Radio(
        n=len(configs),
        tx_power_dbm=np.array([c.txPower for c in configs], dtype=float),
        gain_dbi=np.array([c.antennaGain for c in configs], dtype=float),
        height_offset_m=np.array([c.heightOffset for c in configs], dtype=float),
        freq_hz=np.array([c.freq_hz() for c in configs], dtype=float),
        noise_dbm=np.array([c.noiseFloor for c in configs], dtype=float),
        cca_dbm=np.array([c.cca for c in configs], dtype=float),
        mode=mode,
    )


def describe_radio(r: RadioConfig) -> dict[str, Any]:
    """JSON-able summary of a radio (for summaries and the viewer)."""
    return {"tx_power_dbm": r.txPower, "gain_dbi": r.antennaGain, "freq_hz": r.freq_hz(), "mode": r.mode}


__all__ = [
    "MODES",
    "Association",
    "Emulation",
    "Mac",
    "Missions",
    "Network",
    "PropagationSection",
    "RadioConfig",
    "describe_radio",
    "radio_set",
]


def link_state(
    cfg: Network,
    model: Any,
    rng: Any = None,
    emit: Any = None,
) -> Any:
    """The run's :class:`~skyemu.net.linkstate.LinkState` from the ``network`` section and a compiled world
    (``model``: vehicle ``names``, ``player(i).group``, ``base_stations`` with ``antenna_pos()``,
    ``buildings``). ``rng``: the shadowing field's generator; ``emit``: association events."""
    import numpy as np

    from skyemu.net.linkstate import LinkParams, LinkState

    stations = list(model.base_stations)
    n = len(model.names)
    vradio = radio_set([cfg.vehicle_radio(model.player(i).group) for i in range(n)])
    sradio = radio_set([cfg.station_radio(b.name) for b in stations])
    prop = cfg.propagation
    grid = building_grid(model.buildings) if prop.buildings and cfg.compat is None else None
    a = cfg.association
    params = LinkParams(a.threshold, a.hysteresis, a.minDwell, cfg.compat, prop.uses_shadowing())
    station_pos = np.array([b.antenna_pos() for b in stations], dtype=float).reshape(-1, 3)
    return LinkState(
        list(model.names), [b.name for b in stations], station_pos, vradio, sradio, prop.to_config(), grid,
        params, rng, emit,
    )  # fmt: skip


def building_grid(buildings: list, cell_size_m: float = 1.0) -> Any:
    """Line-of-sight :class:`~skyemu.net.los.BuildingGrid` of the compiled world's buildings (scenario
    ``Building`` objects), None if there are none."""
    import numpy as np

    from skyemu.net.los import BuildingGrid

    if not buildings:
        return None
    center = np.array([[b.center[0], b.center[1], b.size[2] / 2] for b in buildings], dtype=float)
    half = np.array([[b.size[0] / 2, b.size[1] / 2, b.size[2] / 2] for b in buildings], dtype=float)
    yaw = np.radians([b.yaw_deg for b in buildings])
    return BuildingGrid(center, half, yaw, cell_size_m=cell_size_m)
