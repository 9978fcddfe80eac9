# The foundation demo: a Panda with a probe presses a box standing on a table.
# Schema: docs/scene_schema.md. Units: metres, radians (euler_deg in degrees).
robot:
  q0: [0.0, -0.35, 0.0, -2.4, 0.0, 2.05, 0.785398]
  tool: {type: probe, length: 0.06, tip_radius: 0.004}
  ft_sensor: true
sensors:  # a real Franka's estimate (robot/sensing.py); `--set sensing=ideal` for the exact model
  profile: franka
safety:
  tcp_speed_limit: 0.5
fixtures:
  - {type: table, name: table, pos: [0.55, 0.0, 0.0], size: [0.6, 0.9, 0.04]}
  - {type: box, name: box, pos: [0.5, 0.0, 0.04], size: [0.12, 0.12, 0.06], fixed: true}
