"""Logistics: missions, packages, the drone delivery state machine, route planning, ground vehicles.

* :mod:`.missions` — mission generator, the original's message shape, the 9-checkpoint route;
* :mod:`.link` — the mission delivery interface (``sim.mission_link``) and its in-process default;
* :mod:`.drone` — ``DroneInternalLogistics`` (also ``DroneRouthPlanning``, ``DroneCurrentState``,
  ``DroneInternalLogistics2``, ``DronePathPlanning``): the 15-step ``PickAndDelivery`` state machine;
* :mod:`.planner` — obstacles of the compiled world, exact segment test, 3-D grid A*;
* :mod:`.packages` — package bodies: place, attach (weld), release, recycle;
* :mod:`.car` — ``CarPIDControlled``, ``CarPathPlanning`` (road route following);
* :mod:`.checks` — scenario rules of the ``logistics`` section;
* :mod:`.extension` — the logistics centre (queue, policy, ``missions.csv``, summary) and the car stages;
  imported by :mod:`skyemu.sim.extensions` (it imports ``skyemu.sim``; nothing else here does).

May import scenario, model, dynamics, control, behaviours; the simulation object arrives at run time.
"""

from skyemu.behaviors.logistics import car, checks, drone  # noqa: F401  (registration side effects)
