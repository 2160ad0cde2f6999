// The portable firmware core: one call of step() per control tick (the board's periodic timer).
// Reads the encoders, handles the host's frames, runs the failsafe state machine, estimates the
// state, computes the motor signals (the host's commands, or the on-board MPC: the paper's mode),
// clamps and rate-limits them, drives the motors and streams measurements/telemetry. A motor
// command counts only if it answers one of the board's measurements of the last link timeout
// (its k, as the gateway maps it): stale or forged ones are refused and counted. Each command
// carries the host MPC's plan (packetized predictive control): a sample whose command is missing
// flies the plan's input for it, through the same bounds and rate limit, and counts it.
//
//   disarmed --Arm(mode)--> armed --first sample--> running
//      ^                                              |
//      +------ Disarm -------- failsafe <-------------+  link lost, non-finite state, solver fault
//
// Motors are at 0 in disarmed and failsafe. In host-control (and motor-test) mode the link times
// out when no motor command arrives for `link_timeout` seconds, or earlier when a sample's command
// is missing and the plan in force has no input left for it; in on-board MPC mode when no frame at
// all (set-point or heartbeat) arrives for that long. Failsafe is left only by Disarm then Arm.
// Single precision, fixed sizes, no heap, no exceptions.
#pragma once

#include <cstdint>

#include "heli/controller/incremental_mpc.hpp"
#include "heli/estimator/estimators.hpp"
#include "heli/firmware/board.hpp"
#include "heli/protocol/protocol.hpp"

namespace heli::fw {

struct FirmwareConfig {
  RigParameters model;             // the on-board MPC's model
  MpcTuning mpc;                   // Ts, horizons, weights, bounds (MODEL.md defaults)
  DerivativeFilterSettings derivative_filter;  // the paper's estimator, with the low-pass
  int encoder_counts_per_rev = 4096;  // quadrature counts per revolution
  double link_timeout = 0.2;       // s
  double status_period = 1.0;      // s
  int max_held_samples = 10;       // non-optimal solves in a row before the solver fault
  double theta_limit = 0.6;        // rad, |set-point| accepted on board
  double psi_limit = 3.14159;      // rad
  double motor_test_max = 15.0;    // %, each motor's limit in motor-test mode (heli board check)
};

class Firmware {
 public:
  // Builds the MPC and the estimator; false if the configuration is invalid (the board then stays
  // disarmed with motors off).
  bool configure(const FirmwareConfig& config);
  void step(Board& board);
  // The fault that reset the board (the port finds it at boot): sent after every Status from now on.
  void report_fault(const proto::FaultReport& report) {
    fault_report_ = report;
    has_fault_report_ = true;
  }

  proto::BoardState state() const { return state_; }
  proto::Mode mode() const { return mode_; }
  proto::Fault fault() const { return fault_; }
  const proto::FrameDecoder::Counters& link_counters() const { return decoder_.counters(); }
  std::uint32_t tx_dropped() const { return tx_dropped_; }
  // Motor commands refused as stale or from the future, and motor signals the limits clipped.
  std::uint32_t commands_refused() const { return commands_refused_; }
  std::uint32_t commands_clipped() const { return commands_clipped_; }
  // Samples flown on a command's plan because their own command was missing (Diagnostics).
  std::uint32_t plan_samples() const { return plan_samples_; }

 private:
  using Mpc = IncrementalMpc<float>;
  void receive(Board& board);
  void handle(const proto::Message& m);
  void enter(proto::BoardState state, proto::Fault fault);
  // The motor signals of this sample: the host's command or the on-board MPC's, then clamped
  // to the bounds and rate-limited against the previous sample.
  void control(Board& board, float theta, float psi);
  bool host_input(Mpc::Input& wanted);
  void take_command(const proto::MotorCommand& c);
  Mpc::Input safe(const Mpc::Input& wanted);
  bool fresh(std::uint32_t k) const;
  void send(Board& board, proto::Message& m);
  void send_measurement(Board& board, float theta, float psi, const Mpc::Input& applied);
  void send_status(Board& board);

  FirmwareConfig config_;
  bool configured_ = false;
  IncrementalMpc<float> mpc_;
  DerivativeFilter<float> estimator_;
  proto::FrameDecoder decoder_;
  proto::SequenceTracker sequence_;
  proto::BoardState state_ = proto::BoardState::disarmed;
  proto::Mode mode_ = proto::Mode::host_control;
  proto::Fault fault_ = proto::Fault::none;
  std::uint16_t tx_seq_ = 0;
  std::uint32_t k_ = 0;
  std::uint32_t link_timeout_ticks_ = 0, status_ticks_ = 0;
  std::uint32_t ticks_since_link_ = 0, ticks_since_status_ = 0;
  int held_in_a_row_ = 0;
  bool state_changed_ = true;
  Mpc::Output ysp_ = Mpc::Output::Zero();
  Mpc::Input u_ = Mpc::Input::Zero();  // applied over the current sample
  Mpc::Input trim_ = Mpc::Input::Zero();
  Mpc::Input host_command_ = Mpc::Input::Zero();  // u(k) of the command in force
  Mpc::Input plan_[proto::kMaxPlan];              // its plan u(k+1|k) .. u(k+plan_length_|k)
  int plan_length_ = 0;
  ActuatorLimits<float> limits_;
  std::uint32_t last_command_k_ = 0;
  bool has_command_k_ = false;
  std::uint32_t commands_refused_ = 0, commands_clipped_ = 0, plan_samples_ = 0;
  Eigen::Matrix<float, kStates, 1> x_prev_ = Eigen::Matrix<float, kStates, 1>::Zero();
  bool estimator_started_ = false;
  proto::FaultReport fault_report_{};
  bool has_fault_report_ = false;
  std::uint32_t tx_dropped_ = 0;
};

}  // namespace heli::fw
