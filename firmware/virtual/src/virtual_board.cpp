#include "heli/firmware/virtual_board.hpp"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include "heli/common/node.hpp"
#include "heli/common/realtime.hpp"
#include "heli/plant/rig_io.hpp"

namespace heli {
namespace {

std::atomic<bool> g_unplug{false};
void on_usr1(int) { g_unplug = true; }

// A hand on one axis: moves it from where it was by `by` rad over `duration` s, then holds it.
struct Hand {
  bool holding = false;
  double from = 0, by = 0, t0 = 0, duration = 1;
};

// Lines from stdin, read by a thread so that the board's loop never blocks on them.
class HandInput {
 public:
  void start() {
    std::thread([this] {
      std::string line;
      while (std::getline(std::cin, line)) {
        std::lock_guard<std::mutex> lock(mutex_);
        lines_.push_back(line);
      }
    }).detach();
  }
  std::vector<std::string> take() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<std::string> out;
    out.swap(lines_);
    return out;
  }

 private:
  std::mutex mutex_;
  std::vector<std::string> lines_;
};

// The master side of a pseudo-terminal, in raw mode, non-blocking, and its link (the board's
// device path). Closing it removes the link, as unplugging a USB board removes its device node:
// the freed /dev/pts number goes to the next pseudo-terminal opened on the machine, and a gateway
// reconnecting through a link left behind would talk to that one.
class Pty {
 public:
  bool open_new(const std::string& link) {
    link_ = link;
    fd_ = posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd_ < 0 || grantpt(fd_) != 0 || unlockpt(fd_) != 0) return false;
    path_ = ptsname(fd_);
    termios t{};
    tcgetattr(fd_, &t);
    cfmakeraw(&t);
    tcsetattr(fd_, TCSANOW, &t);
    if (!link.empty()) {
      std::error_code ec;
      std::filesystem::remove(link, ec);
      std::filesystem::create_symlink(path_, link, ec);
      if (ec) return false;
    }
    return true;
  }
  void close_it() {
    std::error_code ec;
    if (!link_.empty()) std::filesystem::remove(link_, ec);
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  int fd() const { return fd_; }
  const std::string& path() const { return path_; }

 private:
  int fd_ = -1;
  std::string path_, link_;
};

class VirtualBoard : public fw::Board {
 public:
  VirtualBoard(const Config& config, Pty& pty)
      : config_(config),
        pty_(pty),
        encoders_(0, config.plant.noise_std, config.plant.seed),
        motors_(config.plant.motor_lag, {0, 0}),
        x_(config.plant.initial) {}

  // `move pitch|yaw DEGREES [SECONDS]` or `release`; false for anything else.
  bool hand_command(const std::string& line) {
    std::istringstream in(line);
    std::string verb, axis;
    double degrees = 0, seconds = 1;
    in >> verb;
    if (verb == "release") {
      pitch_hand_.holding = yaw_hand_.holding = false;
      return true;
    }
    if (verb != "move" || !(in >> axis >> degrees) || (axis != "pitch" && axis != "yaw")) return false;
    if (!(in >> seconds)) seconds = 1;
    if (!(seconds > 0) || !std::isfinite(degrees)) return false;
    Hand& h = axis == "pitch" ? pitch_hand_ : yaw_hand_;
    h = {true, axis == "pitch" ? x_.theta : x_.psi, degrees * M_PI / 180, t_, seconds};
    return true;
  }

  // The rig over one sample with the motors as the firmware left them (1 ms RK4 steps); an axis
  // in a hand follows the hand.
  void advance(double Ts) {
    const int steps = int(std::lround(Ts / 1e-3));
    for (int i = 0; i < steps; ++i) {
      const MotorSignals& u = motors_.advance(command_, Ts / steps);
      x_ = rk4_step(config_.plant.params, x_, u, Ts / steps);
      t_ += Ts / steps;
      hold(pitch_hand_, x_.theta, x_.theta_dot);
      hold(yaw_hand_, x_.psi, x_.psi_dot);
      if (config_.plant.rig.pitch_stops) {  // a stop absorbs the motion into it
        const double stop = config_.plant.rig.pitch_stop;
        if (std::abs(x_.theta) > stop) {
          x_.theta = std::copysign(stop, x_.theta);
          x_.theta_dot = 0;
        }
      }
    }
    cycles_ += std::uint32_t(Ts * 1e9);
  }

  void read_encoders(std::int32_t& pitch, std::int32_t& yaw) override {
    const double per_rad = config_.plant.encoder_counts / (2 * M_PI);
    pitch = std::int32_t(std::lround(encoders_.read(x_.theta) * per_rad));
    yaw = std::int32_t(std::lround(encoders_.read(x_.psi) * per_rad));
  }
  void set_motors(float pitch, float yaw) override { command_ = {pitch, yaw}; }
  std::size_t uart_read(std::uint8_t* data, std::size_t capacity) override {
    if (pty_.fd() < 0) return 0;
    const ssize_t n = ::read(pty_.fd(), data, capacity);
    return n > 0 ? std::size_t(n) : 0;
  }
  std::size_t uart_write(const std::uint8_t* data, std::size_t length) override {
    if (pty_.fd() < 0) return 0;
    const ssize_t n = ::write(pty_.fd(), data, length);
    return n > 0 ? std::size_t(n) : 0;
  }
  std::uint32_t cycles() override {
    return std::uint32_t(std::chrono::steady_clock::now().time_since_epoch().count());
  }
  std::uint32_t cycles_per_second() override { return 1000000000u; }
  void kick_watchdog() override {}
  Counters counters() override { return counters_; }
  // The board's loop fell behind the wall clock by more than a tick (a loaded host).
  void count_overrun() { ++counters_.tick_overruns; }

 private:
  void hold(const Hand& h, double& angle, double& rate) const {
    if (!h.holding) return;
    const double f = std::min(1.0, (t_ - h.t0) / h.duration);
    angle = h.from + f * h.by;
    rate = f < 1.0 ? h.by / h.duration : 0.0;
  }

  const Config& config_;
  Pty& pty_;
  Encoders encoders_;  // quantization happens in read_encoders (counts are integers)
  Motors motors_;
  MotorSignals command_{0, 0};
  RigState x_;
  std::uint32_t cycles_ = 0;
  double t_ = 0;
  Hand pitch_hand_, yaw_hand_;
  Counters counters_;
};

}  // namespace

fw::FirmwareConfig firmware_config(const Config& config) {
  fw::FirmwareConfig f;
  f.model = config.model;
  f.mpc = config.mpc;
  f.mpc.qp.feasibility_tolerance = std::max(config.mpc.qp.feasibility_tolerance, 1e-5);  // single precision
  f.derivative_filter = config.estimator.derivative_filter;
  f.encoder_counts_per_rev = config.plant.encoder_counts > 0 ? config.plant.encoder_counts : 4096;
  f.link_timeout = config.command_timeout;
  f.theta_limit = std::max(std::abs(config.setpoints.theta_min), std::abs(config.setpoints.theta_max));
  f.psi_limit = std::max(std::abs(config.setpoints.psi_min), std::abs(config.setpoints.psi_max));
  return f;
}

int run_board_sim(const Config& config, const BoardSimOptions& options) {
  // A real board has no DDS; the virtual one joins the domain only for its heartbeat on
  // heli/node_state, so `heli sim` can tell a frozen board-sim from a quiet link.
  NodeContext node(config.dds, "board");
  auto& log = node.log;
  fw::Firmware firmware;
  if (!firmware.configure(firmware_config(config))) {
    log->error("the firmware rejected its configuration");
    return 2;
  }
  Pty pty;
  if (!pty.open_new(options.link)) {
    log->error("cannot create a pseudo-terminal{}", options.link.empty() ? "" : " linked at " + options.link);
    return 1;
  }
  std::printf("pty: %s\n", pty.path().c_str());
  std::fflush(stdout);
  log->info("UART on {}{}; Ts {} s at {}x real time", pty.path(), options.link.empty() ? "" : " (" + options.link + ")",
            config.mpc.Ts, options.speed);
  std::signal(SIGUSR1, on_usr1);

  VirtualBoard board(config, pty);
  HandInput hand;
  if (options.hand) hand.start();
  const double Ts = config.mpc.Ts, tick = Ts / options.speed;
  RealTimeClock clock(tick, wall_seconds());
  double replug_at = -1, t = 0;
  proto::BoardState last_state = firmware.state();
  proto::Fault last_fault = firmware.fault();
  node.lifecycle.set(topics::NodeStateValue::running, "UART on " + pty.path());
  for (long k = 0; !stop_requested() && (options.duration <= 0 || t <= options.duration + 1e-9); ++k, t = k * Ts) {
    if (g_unplug.exchange(false)) {
      pty.close_it();
      log->warn("UART unplugged for 1 s at t = {:.2f} s", t);
      replug_at = wall_seconds() + 1.0;
    }
    if (replug_at > 0 && wall_seconds() >= replug_at) {
      replug_at = -1;
      if (pty.open_new(options.link)) log->info("UART back on {}", pty.path());
    }
    for (const std::string& line : hand.take())
      if (!board.hand_command(line)) log->warn("hand: cannot do '{}' (move pitch|yaw DEGREES [SECONDS], release)", line);
    firmware.step(board);
    if (firmware.state() != last_state || firmware.fault() != last_fault)
      log->info("board state {} (fault {}) at t = {:.2f} s", proto::to_string(firmware.state()), proto::to_string(firmware.fault()), t);
    last_state = firmware.state();
    last_fault = firmware.fault();
    board.advance(Ts);
    // Like the real-time plant, a board-sim that fell more than a tick behind restarts its clock
    // (RealTimeClock). The MCU itself is never stalled.
    if (const double late = clock.catch_up(k + 1, wall_seconds()); late > 0) {
      board.count_overrun();
      log->warn("t = {:.2f} s: {:.0f} ms behind real time: clock restarted from now", t, late * 1e3);
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(clock.slot(k + 1) - wall_seconds()));
  }
  pty.close_it();
  if (!options.link.empty()) std::filesystem::remove(options.link);
  log->info("{} samples flown on a command's plan (their command was missing)", firmware.plan_samples());
  return 0;
}

}  // namespace heli
