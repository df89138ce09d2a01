# Task tier "noisy" (MorphEntranceNoisy-v0): the standard task observed through Gaussian noise
# (std 0.01 in observation units on every entry), the attitude time constants drawn within +-30 %
# and the servo slew rate within +-20 % of nominal at every reset (the controller is not told the
# drawn values). With dynamics.model: rigid_body the real vehicle is randomised too: each of its
# masses within +-20 %, its inertia within +-20 %, its rotors' motor constant within +-10 % (the
# onboard controller still computes with the nominal values) and its latency 0-2 control steps
# (nominal 1); the paper model has none of these and draws nothing for them.
extends: default.yaml

noise:
  observation_std: 0.01
  tau_spread: 0.3
  servo_rate_spread: 0.2
  mass_spread: 0.2
  inertia_spread: 0.2
  motor_constant_spread: 0.1
  latency_spread: 1

# in the sensor observation modes the sensors are noisy too (off in privileged mode: nothing reads
# them there)
sensors:
  depth:
    noise:
      enabled: true
  tof:
    noise:
      enabled: true
