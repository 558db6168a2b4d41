"""The controller and the plant apart, as on a bench: the virtual lab
(:mod:`cosim.bench.lab`, ``droopmpc plant-serve``) and the served controller
(:mod:`cosim.bench.serve`, ``droopmpc serve``), talking Modbus TCP or OPC UA."""
