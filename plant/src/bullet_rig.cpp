#include "heli/plant/bullet_rig.hpp"

#include <btBulletDynamicsCommon.h>

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace heli {

static_assert(sizeof(btScalar) == sizeof(double),
              "heli_bullet_rig needs Bullet's double-precision build (link bullet-float64)");

namespace {
constexpr int kYawLink = 0;
constexpr int kPitchLink = 1;
// The colliders exist only so that Bullet puts the multibody into a simulation island (joint
// limit constraints are solved per island and are silently ignored otherwise). They sit in a
// group of their own with an empty mask, so they never generate contacts.
constexpr int kColliderGroup = 1 << 10;
constexpr int kColliderMask = 0;
constexpr double kColliderRadius = 1e-3;  // m
// Pitch link inertia about x and z (see the constructor): tiny but positive.
constexpr double kTinyInertia = 1e-9;  // kg.m^2
// A step is clear of the pitch stops when the gap to either stop exceeds twice the step's travel
// plus this margin; the joint limit acts only once the travel would close the gap.
constexpr double kStopMargin = 1e-3;  // rad
}  // namespace

struct BulletRig::Impl {
  RigParameters params;
  TorqueGains gains;
  RigOptions options;
  long long steps = 0;
  long long world_steps = 0;

  // Declaration order = construction order; the destructor unhooks everything from the world
  // before the members are destroyed in reverse order.
  std::unique_ptr<btDefaultCollisionConfiguration> collision_config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  std::unique_ptr<btMultiBody> body;
  std::unique_ptr<btSphereShape> collider_shape;
  std::unique_ptr<btMultiBodyLinkCollider> colliders[2];
  std::unique_ptr<btMultiBodyJointLimitConstraint> pitch_limit;
  // Bullet's articulated-body scratch, reused by every step.
  btAlignedObjectArray<btScalar> scratch_r;
  btAlignedObjectArray<btVector3> scratch_v;
  btAlignedObjectArray<btMatrix3x3> scratch_m;

  bool step_clear_of_stops(double pitch_torque, double yaw_torque);
  bool clear_of_stops() const;

  ~Impl() {
    if (!world) return;
    if (pitch_limit) world->removeMultiBodyConstraint(pitch_limit.get());
    for (auto& c : colliders)
      if (c) world->removeCollisionObject(c.get());
    if (body) world->removeMultiBody(body.get());
  }
};

BulletRig::BulletRig(const RigParameters& params, const RigOptions& options,
                     const RigState& initial)
    : impl_(std::make_unique<Impl>()) {
  // !(x > 0) also rejects NaN.
  if (!(options.physics_step > 0))
    throw std::invalid_argument("RigOptions.physics_step must be > 0 s, got " +
                                std::to_string(options.physics_step));
  if (!(options.pitch_stop > 0))
    throw std::invalid_argument("RigOptions.pitch_stop must be > 0 rad, got " +
                                std::to_string(options.pitch_stop));
  if (options.pitch_stops && !(std::abs(initial.theta) <= options.pitch_stop))
    throw std::invalid_argument("initial theta " + std::to_string(initial.theta) +
                                " rad is outside the pitch stops +-" +
                                std::to_string(options.pitch_stop));

  Impl& r = *impl_;
  r.params = params;
  r.gains = torque_gains(params);
  r.options = options;

  // The colliders collide with nothing (kColliderMask), so the world never has a contact: a pool
  // of one manifold and one collision algorithm, where Bullet's default of 4096 each is 6.4 MB
  // that its pool allocator touches at construction (the plant's peak RSS: 34.9 -> 28.3 MiB).
  btDefaultCollisionConstructionInfo no_contacts;
  no_contacts.m_defaultMaxPersistentManifoldPoolSize = 1;
  no_contacts.m_defaultMaxCollisionAlgorithmPoolSize = 1;
  r.collision_config = std::make_unique<btDefaultCollisionConfiguration>(no_contacts);
  r.dispatcher = std::make_unique<btCollisionDispatcher>(r.collision_config.get());
  r.broadphase = std::make_unique<btDbvtBroadphase>();
  r.solver = std::make_unique<btMultiBodyConstraintSolver>();
  r.world = std::make_unique<btMultiBodyDynamicsWorld>(r.dispatcher.get(), r.broadphase.get(),
                                                       r.solver.get(), r.collision_config.get());

  // A header/library precision mismatch links fine and then reads garbage (gravity comes back
  // as 0): the round trip catches it before any simulation. Bullet's default is (0,-10,0).
  const btVector3 gravity(0, 0, -params.g);
  r.world->setGravity(gravity);
  const btVector3 read_back = r.world->getGravity();
  if (!(read_back.x() == gravity.x() && read_back.y() == gravity.y() &&
        read_back.z() == gravity.z()))
    throw std::runtime_error(
        "Bullet precision mismatch: gravity set to (0,0," + std::to_string(-params.g) +
        ") reads back as (" + std::to_string(read_back.x()) + "," +
        std::to_string(read_back.y()) + "," + std::to_string(read_back.z()) +
        "); link the bullet-float64 libraries with -DBT_USE_DOUBLE_PRECISION");

  // Fixed base (the stand), two links, never sleeps (a still rig must still respond to inputs).
  r.body = std::make_unique<btMultiBody>(2, 1.0, btVector3(1, 1, 1), /*fixedBase=*/true,
                                         /*canSleep=*/false);
  // Yaw link: centre of mass on the yaw axis, so its mass is irrelevant; it carries J_eq_y about
  // z minus what the pitch link adds at every theta (kTinyInertia, see below).
  const double Jy_link = params.J_eq_y - kTinyInertia;
  r.body->setupRevolute(kYawLink, 1.0, btVector3(Jy_link, Jy_link, Jy_link), -1,
                        btQuaternion::getIdentity(), btVector3(0, 0, 1), btVector3(0, 0, 0),
                        btVector3(0, 0, 0), true);
  // Pitch link: mass m_heli, centre of mass l_cm along x; rotating about -y lifts +x (nose-up).
  // The inertia is about the centre of mass and Bullet adds m*l_cm^2 itself, so
  //   Iyy = J_eq_p            -> pitch denominator J_eq_p + m l_cm^2               (eq 1)
  //   Ixx = Izz = tiny        -> yaw contribution Ixx cos^2 + Izz sin^2 + m l_cm^2 cos^2
  //                              = tiny + m l_cm^2 cos^2(theta)                     (eq 2)
  // Ixx != Izz would add (Izz-Ixx) sin*cos terms that eqs (1)-(2) do not have. The rigid-body
  // Coriolis terms of this inertia are exactly the psi'^2 sin cos and 2 sin cos psi' theta'
  // terms of eqs (1)-(2).
  r.body->setupRevolute(kPitchLink, params.m_heli,
                        btVector3(kTinyInertia, params.J_eq_p, kTinyInertia), kYawLink,
                        btQuaternion::getIdentity(), btVector3(0, -1, 0), btVector3(0, 0, 0),
                        btVector3(params.l_cm, 0, 0), true);
  r.body->finalizeMultiDof();
  // The default link damping (0.04) is an unmodelled drag: friction is B_p, B_y only.
  r.body->setLinearDamping(0);
  r.body->setAngularDamping(0);
  r.body->setJointPos(kYawLink, initial.psi);
  r.body->setJointVel(kYawLink, initial.psi_dot);
  r.body->setJointPos(kPitchLink, initial.theta);
  r.body->setJointVel(kPitchLink, initial.theta_dot);
  r.world->addMultiBody(r.body.get());

  r.collider_shape = std::make_unique<btSphereShape>(kColliderRadius);
  for (int link : {kYawLink, kPitchLink}) {
    auto& c = r.colliders[link];
    c = std::make_unique<btMultiBodyLinkCollider>(r.body.get(), link);
    c->setCollisionShape(r.collider_shape.get());
    r.body->getLink(link).m_collider = c.get();
    r.world->addCollisionObject(c.get(), kColliderGroup, kColliderMask);
  }
  btAlignedObjectArray<btQuaternion> world_to_local;
  btAlignedObjectArray<btVector3> local_origin;
  r.body->updateCollisionObjectWorldTransforms(world_to_local, local_origin);

  // Ample for the articulated-body algorithm on two links, so that no step allocates.
  constexpr int kScratch = 64;
  r.scratch_r.reserve(kScratch);
  r.scratch_v.reserve(kScratch);
  r.scratch_m.reserve(kScratch);
  if (options.pitch_stops) {
    r.pitch_limit = std::make_unique<btMultiBodyJointLimitConstraint>(
        r.body.get(), kPitchLink, -options.pitch_stop, options.pitch_stop);
    r.world->addMultiBodyConstraint(r.pitch_limit.get());
  }
}

BulletRig::~BulletRig() = default;

void BulletRig::step(const MotorSignals& u) {
  Impl& r = *impl_;
  const TorqueGains& k = r.gains;
  // Motor torques and viscous friction of eqs (1)-(2) as joint torques (Bullet ignores
  // m_jointDamping). Thrust as a real force at the lever arm would make the yaw torque scale
  // with cos(theta), which the paper's constant kyy does not. Gravity is Bullet's own, on the
  // offset centre of mass.
  const double pitch_torque =
      k.kpp * u.pitch + k.kpy * u.yaw - r.params.B_p * r.body->getJointVel(kPitchLink);
  const double yaw_torque =
      k.kyy * u.yaw + k.kyp * u.pitch - r.params.B_y * r.body->getJointVel(kYawLink);
  ++r.steps;
  if (r.step_clear_of_stops(pitch_torque, yaw_torque)) return;
  r.body->addJointTorque(kPitchLink, pitch_torque);
  r.body->addJointTorque(kYawLink, yaw_torque);
  // maxSubSteps = 0: exactly one step of physics_step (the default would use 1/60 s sub-steps).
  // Bullet clears the torques after every stepSimulation.
  r.world->stepSimulation(r.options.physics_step, 0);
  ++r.world_steps;
}

// The step btMultiBodyDynamicsWorld::stepSimulation runs for this body (gravity on every link,
// the articulated-body velocity update, the position update), without the world's collision,
// island and constraint-solver passes, which are most of a step's cost. Those passes change
// nothing while the pitch stops cannot act: the joint limit's impulse is zero unless the step's
// travel would close the gap to a stop. Returns false, with the body as it was, when the step
// needs the world.
bool BulletRig::Impl::step_clear_of_stops(double pitch_torque, double yaw_torque) {
  btMultiBody& b = *body;
  const double theta_dot = b.getJointVel(kPitchLink);
  const double psi_dot = b.getJointVel(kYawLink);
  b.addJointTorque(kPitchLink, pitch_torque);
  b.addJointTorque(kYawLink, yaw_torque);
  const btVector3 g = world->getGravity();
  b.addBaseForce(g * b.getBaseMass());
  for (int link : {kYawLink, kPitchLink}) b.addLinkForce(link, g * b.getLinkMass(link));
  const btContactSolverInfo& info = world->getSolverInfo();
  b.computeAccelerationsArticulatedBodyAlgorithmMultiDof(options.physics_step, scratch_r, scratch_v, scratch_m,
                                                         /*isConstraintPass=*/false, info.m_jointFeedbackInWorldSpace,
                                                         info.m_jointFeedbackInJointFrame);
  b.clearForcesAndTorques();
  if (!clear_of_stops()) {
    b.setJointVel(kPitchLink, theta_dot);
    b.setJointVel(kYawLink, psi_dot);
    return false;
  }
  b.stepPositionsMultiDof(options.physics_step);
  return true;
}

// With the velocity the step will travel at.
bool BulletRig::Impl::clear_of_stops() const {
  if (!options.pitch_stops) return true;
  const double theta = body->getJointPos(kPitchLink);
  const double travel = std::abs(body->getJointVel(kPitchLink)) * options.physics_step;
  return options.pitch_stop - std::abs(theta) > 2 * travel + kStopMargin;
}

void BulletRig::advance(const MotorSignals& u, double duration) {
  if (!(duration >= 0))
    throw std::invalid_argument("BulletRig::advance: duration must be >= 0 s, got " +
                                std::to_string(duration));
  const long long n = std::llround(duration / impl_->options.physics_step);
  for (long long i = 0; i < n; ++i) step(u);
}

RigState BulletRig::state() const {
  const btMultiBody& b = *impl_->body;
  return {b.getJointPos(kPitchLink), b.getJointPos(kYawLink), b.getJointVel(kPitchLink),
          b.getJointVel(kYawLink)};
}

long long BulletRig::world_steps() const { return impl_->world_steps; }

double BulletRig::time() const {
  // A step count times the step, so no rounding accumulates.
  return static_cast<double>(impl_->steps) * impl_->options.physics_step;
}

}  // namespace heli
