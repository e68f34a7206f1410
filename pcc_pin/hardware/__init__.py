"""The hardware layer: the control loop on a real (or simulated) arm, its valves and frames.

* :mod:`~pcc_pin.hardware.config`: the TOML run configuration, checked completely up front.
* :mod:`~pcc_pin.hardware.rig`: the configured valves, frames, pipeline and plant;
  :func:`~pcc_pin.hardware.rig.run_hardware`.
* :mod:`~pcc_pin.hardware.loop`: the fixed-rate loop, :func:`~pcc_pin.hardware.loop.run_loop`
  (the valves' rig and the wall clock on :func:`~pcc_pin.control.loop.run_ticks`);
  :mod:`~pcc_pin.hardware.realtime`: its real-time scheduling.
* :mod:`~pcc_pin.hardware.watchdog`: what stops it (limits, deadlines, frame plausibility).
* :mod:`~pcc_pin.hardware.signals`: SIGINT/SIGTERM/SIGHUP vent and stop, never cut a request.
* :mod:`~pcc_pin.hardware.lock`: one owner per valve terminal.
* :mod:`~pcc_pin.hardware.log`: the recorder, the log streamed in chunks; the log classes,
  formats and :func:`~pcc_pin.control.log.load_log` are :mod:`pcc_pin.control.log`.
* :mod:`~pcc_pin.hardware.frames`: frame sources (simulated, replayed);
  :mod:`~pcc_pin.hardware.mocap`: live motion capture (libmotioncapture);
  :mod:`~pcc_pin.hardware.calibration`: the rigid bodies' offsets to their frames.
* :mod:`~pcc_pin.hardware.identify`: ``pcc-pin identify``, the step experiments on the rig.
* :mod:`~pcc_pin.hardware.valves`: chamber allocation and the valve backends (Modbus, CSV,
  simulated), the valves check.
* :mod:`~pcc_pin.hardware.commands`: ``pcc-pin run``, ``identify`` and ``valves check``.
* :mod:`~pcc_pin.hardware.tomltext`: the TOML files pcc-pin writes.
"""
