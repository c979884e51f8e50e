"""Logistics: missions, packages, the drone delivery state machine, route planning, ground vehicles.

* :mod:`.missions` — mission generator, the original's message shape, the 9-checkpoint route;
* :mod:`.link` — the in-process mission link (the default when no extension provides one);
* :mod:`.steps` — the pure mission → steps expansion (checkpoint or A* route, planned truck ride, rescue);
* :mod:`.drone` — ``DroneInternalLogistics`` (also ``DroneRouthPlanning``, ``DroneCurrentState``,
  ``DroneInternalLogistics2``, ``DronePathPlanning``): the 15-step ``PickAndDelivery`` state machine;
* :mod:`.truck` — its truck side: chasing, landing on and riding a truck, the coverage-loss reaction;
* :mod:`.planner` — obstacles of the compiled world, exact segment test, 3-D grid A*;
* :mod:`.packages` — package bodies: place, attach (weld), release, recycle;
* :mod:`.car` — ``CarPIDControlled``, ``CarPathPlanning`` (road route following; the car dynamics and
  controllers run in :mod:`skyemu.sim.ground`);
* :mod:`.checks` — scenario rules of the ``logistics`` section;
* :mod:`.extension` — the logistics centre (queue, policy, ``missions.csv``, summary); found by the
  extension loader by name.

May import scenario, model, dynamics, control, behaviours; the simulation object arrives at run time.
"""

from skyemu.behaviors.logistics import car, checks, drone  # noqa: F401  (registration side effects)
