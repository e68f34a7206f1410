"""The hardware layer: the control loop on a real (or simulated) arm, its valves and frames.

* :mod:`~pcc_pin.hardware.config`: the TOML run configuration, checked completely up front.
* :mod:`~pcc_pin.hardware.rig`: the configured valves, frames, pipeline and plant;
  :func:`~pcc_pin.hardware.rig.run_hardware`.
* :mod:`~pcc_pin.hardware.loop`: the fixed-rate tick loop, :func:`~pcc_pin.hardware.loop.run_loop`.
* :mod:`~pcc_pin.hardware.watchdog`: what stops it (limits, deadlines, frame plausibility).
* :mod:`~pcc_pin.hardware.signals`: SIGINT/SIGTERM/SIGHUP vent and stop, never cut a request.
* :mod:`~pcc_pin.hardware.lock`: one owner per valve terminal.
* :mod:`~pcc_pin.hardware.log`: the log, streamed in chunks; statistics in bounded memory.
* :mod:`~pcc_pin.hardware.frames`: frame sources (simulated, replayed; the mocap adapter slot).
* :mod:`~pcc_pin.hardware.valves`: chamber allocation and the valve backends (Modbus, CSV,
  simulated), the valves check.
* :mod:`~pcc_pin.hardware.commands`: ``pcc-pin run`` and ``pcc-pin valves check``.
"""
