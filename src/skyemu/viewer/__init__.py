"""Live 3-D web view of a run and replay of a finished run, in the browser (viser, optional extra).

What lives here:

- :mod:`.extension` — the run extension: started when ``sim.options["viewer"]`` is set (``skyemu run
  --viewer``); serves the view, snapshots the state at a display rate from a non-blocking stage, controls
  the speed (pause / 1× / 2× / 5× / 10× / max through ``sim.pacer``) and lets the keyboard or a gizmo drive
  the target of a drone whose scenario entry lists ``MoveDroneFromKeyboard``.
- :mod:`.replay` — ``skyemu view RUN_DIR``: the same scene and panel from a run folder's files, with a
  timeline slider, play/pause and speed.
- :mod:`.scene` (static world and posed vehicles as batched meshes), :mod:`.panel` (indicators, fleet
  table, plots, selection), :mod:`.frame` (one display snapshot), :mod:`.keyboard` (target driving),
  :mod:`.geometry` (unit meshes), :mod:`.server` (binding the port).

Imports: viser (only here), and any lower layer (scenario, model, sim). Nothing outside this package imports
it except the CLI and the extension loader, so a build without viser runs headless.

Layer: may import ext, frames, model, net, scenario, sim.
"""

from __future__ import annotations

from skyemu.viewer.frame import Frame, rssi_bars

__all__ = ["Frame", "rssi_bars"]
