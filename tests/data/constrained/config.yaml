# A brisk tuning (Q 50 times MODEL.md's) with MODEL.md's rate limit, so that the constraints of
# eq (24) bind during the constrained scenario; the upper bounds are lowered from 100 % to what
# this rig asks for in it (it never needs 100 %), so that they bind too.
mpc:
  Q: [60, 60]
  R: [0.2, 0.2]
  u_max: [50, 30]
