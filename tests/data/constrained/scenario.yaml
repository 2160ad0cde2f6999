# Steps large enough that the MPC's constraints bind (tests/test_end_to_end.cpp, ConstrainedScenario):
# with config.yaml, the rate limit on both axes, the 0 % bound on both, and the upper bounds.
duration: 60
setpoints:
  - {t: 0, theta: 0, psi: 0}
  - {t: 2, theta: 0.45, psi: 0}       # pitch alone: a big climb
  - {t: 12, theta: 0.45, psi: 1.5}    # yaw alone
  - {t: 22, theta: -0.4, psi: 1.5}    # pitch down past level: Vm_p to 0 %
  - {t: 32, theta: -0.4, psi: -1.0}   # yaw back past zero: Vm_y to 0 %
  - {t: 42, theta: 0.3, psi: 0.5}     # both at once
  - {t: 52, theta: 0, psi: 0}
