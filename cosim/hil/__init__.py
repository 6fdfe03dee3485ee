"""Hardware in the loop over CAN: protocols, bus configuration, a virtual bus and
actuator node, fault injection, the real-time loop and traces.

Modules
-------
protocols      actuator protocols by name (``get_protocol("mit", ...)``), the ActuatorProtocol
               interface and ProtocolError; one package per protocol: ``mit/``, ``cia402/``,
               ``sca/``, each with ``codec``, ``protocol`` and ``node`` (its virtual node)
bus            :class:`BusConfig`, :func:`open_bus`, bus-load check
hub            socketcand-compatible loopback hub (the cross-process virtual bus)
virtual_node   what every protocol's virtual node shares (plant, torque, command timeout)
               and the node's processes
faults         :class:`FaultInjectingBus`
realtime       :class:`RealTimeLoop` at 800 Hz with watchdog and clamping
trace          ASC/BLF traces
sensors        sensor frames: non-joint plant signals (cuff forces) as float32 pairs
offload        slow controller-side components (an 80 Hz layer) in a worker process beside the loop
session        :class:`HILSession`: one ``cosim hil`` run (configuration, pieces, loop, clean-up)
runner         ``cosim hil``: a scenario's controller against the node (plant side = one or more components)
"""

from __future__ import annotations

__all__ = ["protocols", "bus", "hub", "virtual_node", "faults", "realtime", "trace", "sensors", "offload", "session", "runner"]
