<?xml version="1.0"?>
<!--
  tiltctl HIL dialect (MAVLink v2). Includes common.xml so HEARTBEAT, COMMAND_LONG and friends are
  standard. Message ids 42500..42504 are free in every dialect pymavlink 2.4.50 ships (checked against
  all.xml; icarous uses 42000/42001).

  All float fields travel as raw little-endian IEEE-754 binary32, so every bit (NaN payloads included)
  survives the link. Frame sizes (MAVLink v2, unsigned, 12 bytes of framing: STX, len, incompat,
  compat, seq, sysid, compid, msgid[3], crc[2]); v2 trims trailing zero bytes of the payload, so these
  are maxima:
    TILT_TRAJ      103 B payload -> 115 B frame  (once per run)
    TILT_TRAJ_ACK   12 B payload ->  24 B frame  (once per run)
    TILT_STEP_IN    52 B payload ->  64 B frame  (host -> target, every step)
    TILT_STEP_OUT   41 B payload ->  53 B frame  (target -> host, every step)
    TILT_STATUS     40 B payload ->  52 B frame  (periodic / on request / on failsafe; 36 B before the
                                                  outside_envelope extension)
  A 1 kHz loop over a 921600-baud UART (8N1: 92 bytes per ms each way) fits: 64 B in, 53 B out per ms.
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>42</dialect>
  <enums>
    <enum name="TILT_COST_UNIT">
      <description>Unit of the cost field of TILT_STEP_OUT, reported in TILT_TRAJ_ACK.</description>
      <entry value="0" name="TILT_COST_NS"><description>Wall-clock nanoseconds (host board; not deterministic).</description></entry>
      <entry value="1" name="TILT_COST_INSTRUCTIONS"><description>Guest instructions counted under QEMU -icount (deterministic).</description></entry>
      <entry value="2" name="TILT_COST_CYCLES"><description>Core clock cycles (a real board's cycle counter).</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="42500" name="TILT_TRAJ">
      <description>Trajectory upload (host -> target). Calls tilt_ctl_init; answered by TILT_TRAJ_ACK. Resets the step sequence: the next accepted TILT_STEP_IN is step 0.</description>
      <field type="float[6]" name="amplitude">Per-axis sinusoid amplitude (m, rad).</field>
      <field type="float[6]" name="frequency">Per-axis angular frequency (rad/s).</field>
      <field type="float[6]" name="phase">Per-axis phase (rad).</field>
      <field type="float[6]" name="offset">Per-axis offset (m, rad).</field>
      <field type="float" name="dt" units="s">Control period.</field>
      <field type="uint16_t" name="timeout_ms" units="ms">Failsafe timeout in board milliseconds; 0 selects the firmware default (50 ms).</field>
      <field type="uint8_t" name="flags">Reserved, send 0.</field>
    </message>
    <message id="42501" name="TILT_TRAJ_ACK">
      <description>Answer to TILT_TRAJ (target -> host).</description>
      <field type="uint32_t" name="ctl_size" units="bytes">sizeof(tilt_ctl_t) on the target.</field>
      <field type="uint32_t" name="traj_crc">CRC (X.25, as on the wire) of the TILT_TRAJ frame received, so the host can check what arrived.</field>
      <field type="int8_t" name="status">0 = accepted; tilt_ctl_init's status if it refused the values (-3: non-finite, negative frequency, dt &lt;= 0); -11 = implausible (dt outside 1e-5..0.1 s, frequency * dt &gt; pi, reference outside the controller's input range, |phase| &gt; 2^17: firmware_c/tilt_fw.h).</field>
      <field type="uint8_t" name="cost_unit" enum="TILT_COST_UNIT">Unit of TILT_STEP_OUT.cost on this target.</field>
      <field type="uint8_t" name="abi">TILT_RUNTIME_ABI the firmware was built against.</field>
      <field type="uint8_t" name="fw_version">Firmware protocol version (tilt_fw.h TILT_FW_PROTO_VERSION).</field>
    </message>
    <message id="42502" name="TILT_STEP_IN">
      <description>One control step's measured state (host -> target).</description>
      <field type="uint32_t" name="step">Step counter k (t = k * dt); must be last+1, or last (answered from cache).</field>
      <field type="float[6]" name="x">Measured x_bar = [X Y Z phi theta psi] (m, rad).</field>
      <field type="float[6]" name="x_dot">Measured x_bar_dot (m/s, rad/s).</field>
    </message>
    <message id="42503" name="TILT_STEP_OUT">
      <description>One control step's command (target -> host).</description>
      <field type="uint32_t" name="step">Step counter echoed.</field>
      <field type="float[4]" name="w" units="rad/s">Rotor speeds.</field>
      <field type="float[4]" name="beta" units="rad">Hedral angles.</field>
      <field type="uint32_t" name="cost">Cost of tilt_ctl_step as measured by the target, unit in TILT_TRAJ_ACK.cost_unit.</field>
      <field type="int8_t" name="status">Controller status (tilt_status_t of tilt_ctl_api.h: 2 outside the training envelope (flying on), 1 saturated, 0 ok, -1 rejected input, -2 singular, -3 bad argument, -4 outside the training envelope (safe output)) or a firmware status: -10 failsafe (no valid input within the timeout; the command is tilt_ctl_safe_output, step echoes the last valid step, cost 0).</field>
    </message>
    <message id="42504" name="TILT_STATUS">
      <description>Link statistics (target -> host): periodic with HEARTBEAT, on failsafe entry, and on MAV_CMD_REQUEST_MESSAGE. Counters only ever increase (wrap at 2^32).</description>
      <field type="uint32_t" name="frames_ok">Frames that ended with a good CRC (MAVLink v1 and signed ones included).</field>
      <field type="uint32_t" name="bad_crc">Frames with a bad CRC (known message id).</field>
      <field type="uint32_t" name="unknown_id">Frames with an id not in the dialect, or not acted upon (unhandled messages, v1 and signed frames, commands not addressed to this system/component or with a param1 that is no exact integer).</field>
      <field type="uint32_t" name="out_of_order">TILT_STEP_IN with a step neither last+1 nor last, or before a trajectory: dropped.</field>
      <field type="uint32_t" name="repeats">TILT_STEP_IN repeating the last step: answered from cache (also in failsafe, which it leaves).</field>
      <field type="uint32_t" name="failsafe_count">Failsafe entries: watchdog timeouts, and TILT_TRAJ uploads in flight (the safe output until step 0).</field>
      <field type="uint32_t" name="last_step">Last step run.</field>
      <field type="uint32_t" name="parse_errors">Bytes the parser dropped (bad length, bad flags).</field>
      <field type="uint32_t" name="millis" units="ms">Board clock.</field>
      <extensions/>
      <field type="uint32_t" name="outside_envelope">Steps whose status was TILT_OUTSIDE_ENVELOPE (2) or TILT_OUTSIDE_ENVELOPE_SAFE (-4): the state outside the nets' training envelope (tilt_ctl_api.h).</field>
    </message>
  </messages>
</mavlink>
