# Task tier "noisy" (MorphEntranceNoisy-v0): the standard task observed through Gaussian noise
# (std 0.01 in observation units on every entry), the attitude time constants drawn within +-30 %
# and the servo slew rate within +-20 % of nominal at every reset (the controller is not told the
# drawn values).
extends: default.yaml

noise:
  observation_std: 0.01
  tau_spread: 0.3
  servo_rate_spread: 0.2

# in the sensor observation modes the sensors are noisy too (off in privileged mode: nothing reads
# them there)
sensors:
  depth:
    noise:
      enabled: true
  tof:
    noise:
      enabled: true
