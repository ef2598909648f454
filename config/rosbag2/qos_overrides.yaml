# QoS overrides for `ros2 bag record --qos-profile-overrides-path` on the robot_control graph:
# deep reliable queues, so a busy recorder never drops a tick (its default keeps 10).
/joint_states:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/motor_voltage:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/wrench:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/sim_bridge/applied_voltage:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/tf:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/sim_bridge/wrench_marker:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
# sent once, latched (transient local): a recorder started before or after sim_bridge gets them
/robot_description:
  history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
/sim_bridge/plant_description:
  history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
/tf_static:
  history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
/sim_bridge/environment:
  history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
/joint_pd_controller/desired:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/joint_pd_controller/state:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/joint_pid_controller/desired:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/joint_pid_controller/state:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/state_feedback_controller/desired:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/state_feedback_controller/state:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/gravity_pd_controller/desired:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/gravity_pd_controller/state:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/inverse_dynamics_controller/desired:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/inverse_dynamics_controller/state:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/robust_controller/desired:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
/robust_controller/state:
  history: keep_last
  depth: 10000
  reliability: reliable
  durability: volatile
