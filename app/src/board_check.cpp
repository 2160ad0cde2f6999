#include "board_check.hpp"

#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <vector>

#include "heli/common/node.hpp"
#include "heli/gateway/gateway.hpp"
#include "heli/protocol/protocol.hpp"

namespace heli {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMinMoveDegrees = 5;  // an encoder step passes when the axis moved at least this much
constexpr int kNoKey = -1, kEndOfInput = -2;

// Keys one at a time from the terminal (no Enter needed, no echo; Ctrl-C still interrupts).
class Keys {
 public:
  Keys() {
    if (!isatty(STDIN_FILENO) || tcgetattr(STDIN_FILENO, &saved_) != 0) return;
    termios raw = saved_;
    raw.c_lflag &= ~tcflag_t(ICANON | ECHO);
    raw.c_cc[VMIN] = 1;
    raw.c_cc[VTIME] = 0;
    restore_ = tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
  }
  ~Keys() {
    if (restore_) tcsetattr(STDIN_FILENO, TCSANOW, &saved_);
  }
  // A key pressed within timeout_s, kNoKey, or kEndOfInput when stdin is closed.
  int poll(double timeout_s) {
    pollfd p{STDIN_FILENO, POLLIN, 0};
    if (::poll(&p, 1, int(timeout_s * 1000)) <= 0) return kNoKey;
    char c;
    return ::read(STDIN_FILENO, &c, 1) == 1 ? (unsigned char)c : kEndOfInput;
  }

 private:
  termios saved_{};
  bool restore_ = false;
};

// The board's side of the conversation: the latest Status, Measurement and FaultReport.
class Link {
 public:
  ~Link() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool open(const std::string& port, int baud, std::string& error) {
    fd_ = open_serial(port, baud, error);
    return fd_ >= 0;
  }
  // Reads whatever arrives within timeout_s.
  void pump(double timeout_s) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, int(timeout_s * 1000)) <= 0) return;
    std::uint8_t bytes[256];
    const ssize_t n = ::read(fd_, bytes, sizeof bytes);
    proto::Message m;
    for (ssize_t i = 0; i < n; ++i)
      if (decoder_.push(bytes[i], m)) handle(m);
  }
  void send(proto::Message m) {
    m.seq = seq_++;
    std::uint8_t frame[proto::kMaxFrame];
    const std::size_t n = proto::encode_frame(m, frame, sizeof frame);
    if (::write(fd_, frame, n) < 0) return;  // a dead link shows up as missing frames
  }
  void send_simple(proto::MsgId id) {
    proto::Message m;
    m.id = id;
    send(m);
  }
  void arm(proto::Mode mode) {
    proto::Message m;
    m.id = proto::MsgId::arm;
    m.arm.mode = mode;
    send(m);
  }
  // A command answers the board's latest measurement: the board refuses any other k.
  // One command per board sample, answering its newest Measurement (the board takes a command only
  // if it answers a recent measurement and is newer than the one in force: a repeat would be refused).
  // Its plan holds the duty, so a late frame on a slow USB bridge is flown through, not a failsafe.
  void command(float pitch, float yaw) {
    if (measurements == commanded_) return;
    commanded_ = measurements;
    proto::Message m;
    m.id = proto::MsgId::motor_command;
    m.motor_command = {measurement.k, pitch, yaw, proto::kMaxPlan, {}};
    for (int j = 0; j < proto::kMaxPlan; ++j) {
      m.motor_command.plan[2 * j] = pitch;
      m.motor_command.plan[2 * j + 1] = yaw;
    }
    send(m);
  }

  int statuses = 0, measurements = 0, diagnostics_seen = 0;
  proto::Diagnostics diagnostics{};
  proto::Status status{};
  proto::Measurement measurement{};
  bool has_fault = false;
  proto::FaultReport fault{};
  const proto::FrameDecoder::Counters& counters() const { return decoder_.counters(); }

 private:
  void handle(const proto::Message& m) {
    if (m.id == proto::MsgId::status) {
      status = m.status;
      ++statuses;
    } else if (m.id == proto::MsgId::measurement) {
      measurement = m.measurement;
      ++measurements;
    } else if (m.id == proto::MsgId::fault_report) {
      fault = m.fault_report;
      has_fault = true;
    } else if (m.id == proto::MsgId::diagnostics) {
      diagnostics = m.diagnostics;
      ++diagnostics_seen;
    }
  }

  int fd_ = -1;
  proto::FrameDecoder decoder_;
  std::uint16_t seq_ = 0;
  int commanded_ = -1;  // `measurements` when the last command went out
};

enum class Result { pass, fail, warn, skip, not_run };
const char* result_text(Result r) {
  switch (r) {
    case Result::pass: return "PASS";
    case Result::fail: return "FAIL";
    case Result::warn: return "WARN";
    case Result::skip: return "SKIP";
    case Result::not_run: return "-";
  }
  return "?";
}

struct Step {
  const char* name;
  Result result = Result::not_run;
  std::string detail;
};

struct Axis {
  const char* name;         // "pitch", "yaw"
  const char* instruction;  // what to do by hand, in the + direction
  const char* pins;         // where its encoder is wired
  const char* sign;         // the firmware constant that flips it
  bool software_decoded;    // Diagnostics::encoder_errors counts its illegal transitions
};

const char* state_name(proto::BoardState s) {
  switch (s) {
    case proto::BoardState::disarmed: return "disarmed";
    case proto::BoardState::armed: return "armed";
    case proto::BoardState::running: return "running";
    case proto::BoardState::failsafe: return "failsafe";
  }
  return "?";
}

void say(const char* format, ...) __attribute__((format(printf, 1, 2)));
void say(const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::vprintf(format, args);
  va_end(args);
  std::fflush(stdout);
}

class BoardCheck {
 public:
  BoardCheck(const Config& config, const BoardCheckOptions& options)
      : options_(options), counts_per_rev_(config.plant.encoder_counts > 0 ? config.plant.encoder_counts : 4096) {}

  int run() {
    std::string error;
    if (!link_.open(options_.port, options_.baud, error)) {
      std::fprintf(stderr, "heli: board check: cannot open %s: %s\n", options_.port.c_str(), error.c_str());
      return 2;
    }
    say("heli board check on %s at %d baud. Keys: Enter or y to go on; any other key aborts; while a motor "
        "spins, any key stops it.\n\n",
        options_.port.c_str(), options_.baud);
    const int code = steps();
    stop_motors();
    summary();
    return code;
  }

 private:
  enum class Flow { go_on, aborted, interrupted };

  int steps() {
    if (!check_link()) return stop_requested() ? exit_code(Flow::interrupted) : 1;
    check_fault_record();
    for (const Axis& axis : axes_) {
      const Flow f = check_encoder(axis, axis_step(axis));
      if (f != Flow::go_on) return exit_code(f);
    }
    const Flow f = check_motors();
    if (f != Flow::go_on) return exit_code(f);
    for (const Step& s : steps_)
      if (s.result == Result::fail) return 1;
    return 0;
  }

  static int exit_code(Flow f) {
    if (f == Flow::interrupted) {
      say("\ninterrupted\n");
      return 130;
    }
    say("\naborted by a key\n");
    return 3;
  }

  Step& axis_step(const Axis& axis) { return steps_[&axis == &axes_[0] ? 2 : 3]; }

  // Services the link for `seconds` (heartbeats keep it alive), returning early on a key.
  int wait(double seconds) {
    const double end = wall_seconds() + seconds;
    while (wall_seconds() < end && !stop_requested()) {
      link_.pump(0.01);
      heartbeat();
      const int key = keys_.poll(0);
      if (key != kNoKey) return key;
    }
    return kNoKey;
  }
  void heartbeat() {
    if (wall_seconds() - last_heartbeat_ < 0.05) return;
    link_.send_simple(proto::MsgId::heartbeat);
    last_heartbeat_ = wall_seconds();
  }
  // Waits for a key (servicing the link, calling `each` every 0.2 s).
  template <class F>
  int key(F each) {
    for (;;) {
      if (stop_requested()) return kEndOfInput;
      each();
      const int k = wait(0.2);
      if (k != kNoKey) return k;
    }
  }
  // A key other than the one asked for, a closed stdin, or Ctrl-C.
  static Flow stopped() { return stop_requested() ? Flow::interrupted : Flow::aborted; }

  bool check_link() {
    Step& s = steps_[0];
    say("[1/6] link: waiting for the board's Status (it sends one a second)\n");
    const double end = wall_seconds() + 3.0;
    while (link_.statuses == 0 && wall_seconds() < end && !stop_requested()) {
      link_.pump(0.05);
      heartbeat();
    }
    char text[200];
    if (link_.statuses == 0) {
      s.result = Result::fail;
      s.detail = link_.counters().version_errors > 0
                     ? "frames of another protocol version: update the firmware or heli"
                     : "no frame in 3 s: wrong device, a --baud that is not the firmware's (HELI_BAUD), or no firmware";
      say("      FAIL: %s\n", s.detail.c_str());
      return false;
    }
    fresh_diagnostics(link_.diagnostics_seen);
    const proto::Diagnostics& d = link_.diagnostics;
    std::snprintf(text, sizeof text,
                  "protocol version %u, board %s, %u frames ok, %u bad; board counters: %u encoder errors, %u tick "
                  "overruns, %u bytes in / %u frames out dropped",
                  unsigned(proto::kVersion), state_name(link_.status.state), unsigned(link_.counters().frames_ok),
                  unsigned(link_.counters().bad()), unsigned(d.encoder_errors), unsigned(d.tick_overruns),
                  unsigned(d.rx_dropped), unsigned(d.tx_dropped));
    s.result = Result::pass;
    s.detail = text;
    say("      PASS: %s\n", text);
    if (link_.status.state != proto::BoardState::disarmed) link_.send_simple(proto::MsgId::disarm);
    return true;
  }

  // The FaultReport follows the Status it belongs to; one more Status settles it.
  void check_fault_record() {
    Step& s = steps_[1];
    say("[2/6] last fault record\n");
    const int seen = link_.statuses;
    const double end = wall_seconds() + 1.5;
    while (link_.statuses == seen && !link_.has_fault && wall_seconds() < end && !stop_requested()) {
      link_.pump(0.05);
      heartbeat();
    }
    if (link_.has_fault) {
      s.result = Result::warn;
      s.detail = "the board was reset by a fault: " + describe_fault(link_.fault);
    } else {
      s.result = Result::pass;
      s.detail = "none (no fault reset since power-on)";
    }
    say("      %s: %s\n", result_text(s.result), s.detail.c_str());
  }

  // Waits (at most 1.5 s: one a second, after each Status) for a Diagnostics after the first `seen`.
  void fresh_diagnostics(int seen) {
    const double end = wall_seconds() + 1.5;
    while (link_.diagnostics_seen <= seen && wall_seconds() < end && !stop_requested()) {
      link_.pump(0.05);
      heartbeat();
    }
  }

  long counts(double angle) const { return std::lround(angle * counts_per_rev_ / (2 * kPi)); }
  double counts_per_degree() const { return counts_per_rev_ / 360.0; }
  double angle_of(const Axis& axis) const {
    return &axis == &axes_[0] ? link_.measurement.theta : link_.measurement.psi;
  }

  Flow check_encoder(const Axis& axis, Step& s) {
    const int number = &axis == &axes_[0] ? 3 : 4;
    say("[%d/6] %s encoder: %s, then press Enter\n", number, axis.name, axis.instruction);
    link_.pump(0.05);
    const long start = counts(angle_of(axis));
    const int diagnostics_before = link_.diagnostics_seen;
    const std::uint32_t errors_before = link_.diagnostics.encoder_errors;
    long moved = 0;
    const int k = key([&] {
      moved = counts(angle_of(axis)) - start;
      say("\r      %s %+6ld counts  %+7.1f deg   ", axis.name, moved, moved / counts_per_degree());
    });
    say("\n");
    if (k != '\r' && k != '\n') return stopped();
    moved = counts(angle_of(axis)) - start;
    const double degrees = moved / counts_per_degree();
    std::uint32_t illegal = 0;
    if (axis.software_decoded) {  // its decoder counts the transitions it could not follow
      fresh_diagnostics(std::max(diagnostics_before, link_.diagnostics_seen));
      illegal = link_.diagnostics.encoder_errors - errors_before;
    }
    char text[240];
    if (illegal > 0) {
      s.result = Result::fail;
      std::snprintf(text, sizeof text,
                    "%+ld counts, but %u illegal transitions (both pins changed at once): noise or a loose wire on A/B "
                    "(%s), missing pull-ups, or edges faster than the decoder; the angle cannot be trusted",
                    moved, unsigned(illegal), axis.pins);
    } else if (degrees >= kMinMoveDegrees) {
      s.result = Result::pass;
      std::snprintf(text, sizeof text, "%+ld counts = %+.1f deg at %.2f counts/deg: counts up in the + direction", moved,
                    degrees, counts_per_degree());
    } else if (degrees <= -kMinMoveDegrees) {
      s.result = Result::fail;
      std::snprintf(text, sizeof text,
                    "%+ld counts = %+.1f deg: counts down in the + direction; swap A and B (%s) or flip %s", moved,
                    degrees, axis.pins, axis.sign);
    } else {
      s.result = Result::fail;
      std::snprintf(text, sizeof text,
                    "only %+ld counts (%+.1f deg): check the encoder's supply, ground, A/B wires (%s) and levels "
                    "(firmware/README.md)",
                    moved, degrees, axis.pins);
    }
    s.detail = text;
    say("      %s: %s\n", result_text(s.result), text);
    return Flow::go_on;
  }

  Flow check_motors() {
    say("[5/6] motors: are the propellers clear and the rig free to move? Type y to spin each motor in turn at "
        "%.0f %% for %.1f s; n skips the motors\n",
        options_.duty, options_.spin);
    const int k = key([] {});
    if (k == 'n') {
      steps_[4].result = steps_[5].result = Result::skip;
      steps_[4].detail = steps_[5].detail = "skipped: propellers not cleared";
      return Flow::go_on;
    }
    if (k != 'y') return stopped();
    for (int motor = 0; motor < 2; ++motor) {
      const Flow f = spin(motor, steps_[4 + motor]);
      if (f != Flow::go_on) return f;
    }
    return Flow::go_on;
  }

  // One motor at the duty in motor-test mode (the board starts it from 0 % and holds it at or below
  // its own limit), streaming commands every 20 ms; any key stops it.
  Flow spin(int motor, Step& s) {
    const char* name = motor == 0 ? "pitch" : "yaw";
    const char* where = motor == 0 ? "the pitch ESC on J1-14 (PTC2)" : "the yaw ESC on J1-16 (PTC3)";
    say("      %s motor at %.0f %% (any key stops it)\n", name, options_.duty);
    link_.send_simple(proto::MsgId::disarm);  // also clears a failsafe left from before
    link_.arm(proto::Mode::motor_test);
    float highest[2] = {0, 0};
    bool failsafe = false;
    const double end = wall_seconds() + options_.spin;
    while (wall_seconds() < end) {
      const float duty = float(options_.duty);
      link_.command(motor == 0 ? duty : 0.0f, motor == 1 ? duty : 0.0f);
      const int k = wait(0.02);
      highest[0] = std::max(highest[0], link_.measurement.vm_pitch);
      highest[1] = std::max(highest[1], link_.measurement.vm_yaw);
      failsafe = failsafe || link_.status.state == proto::BoardState::failsafe;
      if (k != kNoKey || stop_requested()) {
        stop_motors();
        say("      stopped: board disarmed, motors at %.1f %% / %.1f %%\n", link_.measurement.vm_pitch, link_.measurement.vm_yaw);
        s.result = Result::fail;
        s.detail = "stopped by a key";
        return stopped();
      }
    }
    stop_motors();
    const float mine = highest[motor], other = highest[1 - motor];
    say("      applied up to %.1f %% (the other motor %.1f %%); stopped, motors at %.1f %% / %.1f %%\n", mine, other,
        link_.measurement.vm_pitch, link_.measurement.vm_yaw);
    char text[200];
    if (failsafe || mine < float(options_.duty) - 0.5f || mine > float(options_.duty) + 0.01f || other != 0.0f) {
      s.result = Result::fail;
      std::snprintf(text, sizeof text, "the board applied %.1f %% (other motor %.1f %%)%s", mine, other,
                    failsafe ? " and went to failsafe" : "");
      s.detail = text;
      return Flow::go_on;
    }
    say("      did the %s propeller spin? (y/n)\n", name);
    const int k = key([] {});
    if (k != 'y' && k != 'n') return stopped();
    s.result = k == 'y' ? Result::pass : Result::fail;
    std::snprintf(text, sizeof text, k == 'y' ? "%.1f %% applied and seen turning"
                                              : "%.1f %% applied but not seen turning: check the signal and ground of %s, "
                                                "and that the ESC is calibrated to 1000..2000 us",
                  mine, where);
    s.detail = text;
    return Flow::go_on;
  }

  // Disarms and waits (at most 1 s) until the board says so and the motors read 0 %.
  void stop_motors() {
    const double end = wall_seconds() + 1.0;
    do {
      link_.send_simple(proto::MsgId::disarm);
      link_.pump(0.05);
    } while (wall_seconds() < end && !(link_.status.state == proto::BoardState::disarmed &&
                                       link_.measurement.vm_pitch == 0.0f && link_.measurement.vm_yaw == 0.0f));
  }

  void summary() {
    say("\n[6/6] summary\n");
    for (const Step& s : steps_) say("  %-14s %-4s  %s\n", s.name, result_text(s.result), s.detail.c_str());
  }

  BoardCheckOptions options_;
  int counts_per_rev_;
  Link link_;
  Keys keys_;
  double last_heartbeat_ = 0;
  const Axis axes_[2] = {
      {"pitch", "lift the nose by hand by about 20 degrees (nose-up is +)", "J1-7/J1-9, PTC8/PTC9", "kPitchEncoderSign",
       true},
      {"yaw", "turn the rig counter-clockwise seen from above by about 30 degrees (+)", "J1-1/J1-3, PTB18/PTB19",
       "kYawEncoderSign", false}};
  std::vector<Step> steps_ = {{"link", Result::not_run, ""},          {"fault record", Result::not_run, ""},
                              {"pitch encoder", Result::not_run, ""}, {"yaw encoder", Result::not_run, ""},
                              {"pitch motor", Result::not_run, ""},   {"yaw motor", Result::not_run, ""}};
};

}  // namespace

int run_board_check(const Config& config, const BoardCheckOptions& options) { return BoardCheck(config, options).run(); }

}  // namespace heli
