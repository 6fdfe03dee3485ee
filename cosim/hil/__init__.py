"""Hardware in the loop over CAN: protocols, bus configuration, a virtual bus and
actuator node, fault injection, the real-time loop and traces.

Modules
-------
protocols      actuator protocols by name (``get_protocol("mit", ...)``)
protocols.mit  MIT mini-cheetah codec (bit-exact with the firmware)
protocols.cia402_protocol  CiA 402 drives in cyclic synchronous torque mode (PDOs, SYNC, SDO set-up)
dbc            DBC text of the MIT frames (``data/mit_ak80_9.dbc``)
bus            :class:`BusConfig`, :func:`open_bus`, bus-load check
hub            socketcand-compatible loopback hub (the cross-process virtual bus)
node           virtual MIT actuator node with a pluggable plant
faults         :class:`FaultInjectingBus`
realtime       :class:`RealTimeLoop` at 800 Hz with watchdog and clamping
trace          ASC/BLF traces
cia402         simulated CiA 402 drive (canopen LocalNode) for the canopen master
sensors        sensor frames: non-joint plant signals (cuff forces) as float32 pairs
offload        slow controller-side components (an 80 Hz layer) in a worker process beside the loop
runner         ``cosim hil``: a scenario's controller against the node (plant side = one or more components)
"""

from __future__ import annotations

__all__ = ["protocols", "dbc", "bus", "hub", "node", "faults", "realtime", "trace", "cia402", "sensors", "offload"]
