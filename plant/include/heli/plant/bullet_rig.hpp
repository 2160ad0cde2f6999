// The 2-DOF rig as a Bullet multibody (double precision): the "real" plant the controller flies,
// checked against the RK4 integration of eqs (1)-(2) in tests/test_bullet_rig.cpp.
#pragma once

#include <memory>

#include "heli/model/nonlinear_model.hpp"
#include "heli/model/parameters.hpp"

namespace heli {

struct RigOptions {
  double physics_step = 1e-3;              // s, one Bullet step (Bullet's integrator is 1st order)
  bool pitch_stops = true;                 // mechanical stops on the pitch joint
  double pitch_stop = 0.6981317007977318;  // rad (40 deg), symmetric +-
};

// A yaw link (revolute about +z) carrying a pitch link (revolute about -y, so +theta is nose-up)
// whose centre of mass sits l_cm ahead of the pitch axis. Motor torques of eqs (1)-(2) and the
// viscous friction are joint torques; gravity acts on the offset centre of mass; the pitch stops
// are a joint-limit constraint. Bullet's world (and its constraint solver) steps the rig only
// near the stops; elsewhere the multibody is stepped directly, with the same result.
class BulletRig {
 public:
  // Throws std::invalid_argument for bad options or an initial theta outside the stops, and
  // std::runtime_error if Bullet's library does not match the double-precision headers.
  BulletRig(const RigParameters& params, const RigOptions& options, const RigState& initial);
  ~BulletRig();
  BulletRig(const BulletRig&) = delete;
  BulletRig& operator=(const BulletRig&) = delete;

  void step(const MotorSignals& u);                       // one physics_step with u (%) held
  void advance(const MotorSignals& u, double duration);   // round(duration/physics_step) steps
  RigState state() const;  // theta, psi, theta_dot, psi_dot read from the joints
  double time() const;     // simulated seconds since construction
  long long world_steps() const;  // steps near the pitch stops, through Bullet's world

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace heli
