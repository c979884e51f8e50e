"""Status reports of a drone out of coverage (what the fourth scenario's DRO001A does far from the station):
repeated copies of one status replace each other instead of piling up retransmissions; every distinct
status change still reaches the centre, once, when the drone is back in range."""

from __future__ import annotations

import numpy as np

from skyemu.net.apps.missions import NetworkMissionLink
from skyemu.net.channel import PropagationConfig, Radio
from skyemu.net.simnet import NetParams, SimNetwork


def test_reports_out_of_coverage_supersede_and_arrive_once_back_in_range():
    net = SimNetwork(
        ["DRO001A"], ["bs1"], np.array([[0.0, 0.0, 10.0]]), Radio(n=1), Radio(n=1),
        PropagationConfig(), None, NetParams(), 3,
    )  # fmt: skip
    link = NetworkMissionLink(net, 1, [0], ack_timeout=1.0, max_attempts=100)
    got: list[dict] = []
    link.on_status(lambda i, s: got.append(s))
    far, near = np.array([[5000.0, 0, 20]]), np.array([[40.0, 0, 20]])
    t = 0.0
    net.update(t, far)
    for k in range(20):  # 20 s out of range: a periodic report every 5 s, two status changes
        if k % 5 == 0:
            link.report(0, {"missionId": "m1", "missionStatus": "InProgress", "k": k})
        if k == 12:
            link.report(0, {"missionId": "m1", "missionStatus": "PackageDelivered"})
        for _ in range(10):
            t += 0.1
            net.update(t, far)
            net.advance(t)
    assert got == [] and link.statuses_superseded == 3
    sent_out = int(net.sent[0])
    # ~1 copy per distinct status per second (20 + 8, + 1 per superseding); one transfer per report: 58
    assert sent_out <= 20 + 8 + 3 + 2
    for _ in range(30):
        t += 0.1
        net.update(t, near)
        net.advance(t)
    assert sorted(s["missionStatus"] for s in got) == ["InProgress", "PackageDelivered"]
    assert next(s for s in got if s["missionStatus"] == "InProgress")["k"] == 15  # the newest copy
    assert link.summary()["statuses_superseded"] == 3
