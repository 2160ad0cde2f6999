// heli board check in a real pseudo-terminal against heli board-sim (the firmware core on the
// virtual rig), with scripted answers and a scripted hand on the axes: the whole bring-up passing,
// a key that stops a spinning motor, wrong and missing encoder counts, a fault record from a board,
// and bad input.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <pty.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <regex>
#include <string>
#include <thread>

#include "heli/protocol/protocol.hpp"
#include "process_support.hpp"

namespace heli {
namespace {

using Clock = std::chrono::steady_clock;

// heli board-sim --hand with a pipe on its stdin: the hand that moves the axes.
class HandBoard {
 public:
  explicit HandBoard(const std::string& dir) : link_(dir + "/board.pty"), out_(dir + "/board.out"), err_(dir + "/board.err") {
    int pipe_fds[2];
    if (pipe(pipe_fds) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(pipe_fds[0], STDIN_FILENO);
      close(pipe_fds[1]);
      if (!freopen(out_.c_str(), "w", stdout) || !freopen(err_.c_str(), "w", stderr)) _exit(126);
      // Off domain 0, where a user may be flying: the board-sim joins it only for its heartbeat.
      execl(HELI_EXECUTABLE, HELI_EXECUTABLE, "board-sim", "--hand", "--domain", "172", "--link", link_.c_str(), (char*)nullptr);
      _exit(127);
    }
    close(pipe_fds[0]);
    hand_ = pipe_fds[1];
  }
  ~HandBoard() {
    if (hand_ >= 0) close(hand_);
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  bool wait_ready(double timeout_s) const {
    const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < end) {
      if (test::Process::slurp(out_).find("pty: ") != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  void hand(const std::string& line) const { ASSERT_EQ(write(hand_, (line + "\n").data(), line.size() + 1), ssize_t(line.size() + 1)); }
  const std::string& link() const { return link_; }
  std::string log() const { return test::Process::slurp(err_); }

 private:
  std::string link_, out_, err_;
  pid_t pid_ = -1;
  int hand_ = -1;
};

// heli board check on the slave side of a pseudo-terminal: its stdin and stdout are a terminal.
class Terminal {
 public:
  explicit Terminal(const std::vector<std::string>& args) {
    std::vector<std::string> copy = args;
    std::vector<char*> argv{const_cast<char*>(HELI_EXECUTABLE)};
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = forkpty(&master_, nullptr, nullptr, nullptr);
    if (pid_ == 0) {
      execv(HELI_EXECUTABLE, argv.data());
      _exit(127);
    }
    fcntl(master_, F_SETFL, O_NONBLOCK);
  }
  ~Terminal() {
    if (!exited_ && pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    close(master_);
  }
  // Reads until the screen (everything printed after `from_`) matches; true if it did in time.
  bool expect(const std::string& pattern, double timeout_s = 30) {
    const std::regex re(pattern);
    const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < end) {
      read_some();
      std::smatch m;
      const std::string rest = screen_.substr(from_);
      if (std::regex_search(rest, m, re)) {
        from_ += m.position(0) + m.length(0);
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  void type(const std::string& keys) { ASSERT_EQ(write(master_, keys.data(), keys.size()), ssize_t(keys.size())); }
  int exit_code(double timeout_s = 30) {
    const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
    int status = 0;
    while (Clock::now() < end) {
      read_some();
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        read_some();
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -2;
  }
  const std::string& screen() const { return screen_; }

 private:
  void read_some() {
    char buffer[4096];
    for (ssize_t n; (n = read(master_, buffer, sizeof buffer)) > 0;) screen_.append(buffer, std::size_t(n));
  }
  int master_ = -1;
  pid_t pid_ = -1;
  bool exited_ = false;
  std::string screen_;
  std::size_t from_ = 0;
};

struct Rig {
  std::string dir;
  HandBoard board;
  explicit Rig(const std::string& name) : dir(test::make_test_dir(name)), board(dir) {}
};

// Holds the pitch where it rests (the hand takes it before the check looks at it).
void start(Rig& rig) {
  ASSERT_TRUE(rig.board.wait_ready(20)) << rig.board.log();
  rig.board.hand("move pitch 0 0.1");
}

TEST(BoardCheck, AWholeBringUpPassesAndSaysWhatPassed) {
  Rig rig("check-pass");
  ASSERT_NO_FATAL_FAILURE(start(rig));
  Terminal check({"board", "check", "--port", rig.board.link(), "--spin", "1"});
  ASSERT_TRUE(check.expect(R"(\[1/6\] link)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(PASS: protocol version 2, board disarmed)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(\[2/6\] last fault record\s+PASS: none)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(\[3/6\] pitch encoder: lift the nose)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(pitch +\+0 counts)")) << check.screen();  // the check has its start
  rig.board.hand("move pitch 20 0.5");
  ASSERT_TRUE(check.expect(R"(pitch +\+22[78] counts)")) << check.screen();
  check.type("\r");
  ASSERT_TRUE(check.expect(R"(PASS: \+22[78] counts = \+20\.0 deg at 11\.38 counts/deg: counts up)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(\[4/6\] yaw encoder: turn the rig counter-clockwise)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(yaw +\+0 counts)")) << check.screen();  // the check has its start
  rig.board.hand("move yaw 30 0.5");
  ASSERT_TRUE(check.expect(R"(yaw +\+34[012] counts)")) << check.screen();
  check.type("\r");
  ASSERT_TRUE(check.expect(R"(PASS: \+34[012] counts = \+30\.0 deg)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(\[5/6\] motors: are the propellers clear)")) << check.screen();
  check.type("y");
  ASSERT_TRUE(check.expect(R"(pitch motor at 10 %)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(applied up to 10\.0 % \(the other motor 0\.0 %\); stopped, motors at 0\.0 % / 0\.0 %)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(did the pitch propeller spin\? \(y/n\))")) << check.screen();
  check.type("y");
  ASSERT_TRUE(check.expect(R"(applied up to 10\.0 % \(the other motor 0\.0 %\); stopped, motors at 0\.0 % / 0\.0 %)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(did the yaw propeller spin\? \(y/n\))")) << check.screen();
  check.type("y");
  EXPECT_EQ(check.exit_code(), 0) << check.screen();
  for (const char* line : {R"(link +PASS  protocol version 2)", R"(fault record +PASS  none)", R"(pitch encoder +PASS  \+22[78] counts)",
                           R"(yaw encoder +PASS  \+34[012] counts)", R"(pitch motor +PASS  10\.0 % applied and seen turning)",
                           R"(yaw motor +PASS  10\.0 % applied and seen turning)"})
    EXPECT_TRUE(std::regex_search(check.screen(), std::regex(line))) << line << "\n" << check.screen();
  // The board itself: armed in motor-test mode twice, back to disarmed each time.
  const std::string log = rig.board.log();
  EXPECT_NE(log.find("board state running (fault none)"), std::string::npos) << log;
  EXPECT_EQ(log.find("board state failsafe"), std::string::npos) << "the board went to failsafe:\n" << log;
}

// Moves each axis by hand through the encoder steps and answers that the propellers are clear.
void pass_encoders_and_clear_the_propellers(Rig& rig, Terminal& check) {
  ASSERT_TRUE(check.expect(R"(\[3/6\] pitch encoder)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(pitch +\+0 counts)")) << check.screen();  // the check has its start
  rig.board.hand("move pitch 20 0.2");
  ASSERT_TRUE(check.expect(R"(pitch +\+22[78] counts)")) << check.screen();
  check.type("\r");
  ASSERT_TRUE(check.expect(R"(\[4/6\] yaw encoder)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(yaw +\+0 counts)")) << check.screen();  // the check has its start
  rig.board.hand("move yaw 30 0.2");
  ASSERT_TRUE(check.expect(R"(yaw +\+34[012] counts)")) << check.screen();
  check.type("\r");
  ASSERT_TRUE(check.expect(R"(\[5/6\] motors)")) << check.screen();
  check.type("y");
}

TEST(BoardCheck, AnyKeyStopsASpinningMotorAndLeavesTheBoardDisarmed) {
  Rig rig("check-stop");
  ASSERT_NO_FATAL_FAILURE(start(rig));
  Terminal check({"board", "check", "--port", rig.board.link(), "--spin", "10"});
  ASSERT_NO_FATAL_FAILURE(pass_encoders_and_clear_the_propellers(rig, check));
  ASSERT_TRUE(check.expect(R"(pitch motor at 10 % \(any key stops it\))")) << check.screen();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  check.type(" ");
  ASSERT_TRUE(check.expect(R"(stopped: board disarmed, motors at 0\.0 % / 0\.0 %)")) << check.screen();
  EXPECT_EQ(check.exit_code(), 3) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(aborted by a key)"))) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(pitch motor +FAIL  stopped by a key)"))) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(yaw motor +-)"))) << check.screen();
  const std::string log = rig.board.log();
  const std::size_t running = log.rfind("board state running"), disarmed = log.rfind("board state disarmed");
  ASSERT_NE(running, std::string::npos) << log;
  ASSERT_NE(disarmed, std::string::npos) << log;
  EXPECT_GT(disarmed, running) << log;
}

TEST(BoardCheck, CtrlCDuringASpinStopsTheMotorAndExits130) {
  Rig rig("check-ctrl-c");
  ASSERT_NO_FATAL_FAILURE(start(rig));
  Terminal check({"board", "check", "--port", rig.board.link(), "--spin", "10"});
  ASSERT_NO_FATAL_FAILURE(pass_encoders_and_clear_the_propellers(rig, check));
  ASSERT_TRUE(check.expect(R"(pitch motor at 10 %)")) << check.screen();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  check.type("\x03");  // the terminal turns it into SIGINT
  ASSERT_TRUE(check.expect(R"(stopped: board disarmed, motors at 0\.0 % / 0\.0 %)")) << check.screen();
  EXPECT_EQ(check.exit_code(), 130) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(interrupted)"))) << check.screen();
}

TEST(BoardCheck, ReversedAndMissingCountsFailWithWhatToCheck) {
  Rig rig("check-wiring");
  ASSERT_NO_FATAL_FAILURE(start(rig));
  Terminal check({"board", "check", "--port", rig.board.link()});
  ASSERT_TRUE(check.expect(R"(\[3/6\] pitch encoder)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(pitch +\+0 counts)")) << check.screen();  // the check has its start
  rig.board.hand("move pitch -20 0.2");  // as if A and B were swapped
  ASSERT_TRUE(check.expect(R"(pitch +-22[78] counts)")) << check.screen();
  check.type("\r");
  ASSERT_TRUE(check.expect(R"(FAIL: -22[78] counts = -20\.0 deg: counts down in the \+ direction; swap A and B \(J1-7/J1-9, PTC8/PTC9\))"))
      << check.screen();
  ASSERT_TRUE(check.expect(R"(\[4/6\] yaw encoder)")) << check.screen();
  check.type("\r");  // the yaw encoder is not counting at all
  ASSERT_TRUE(check.expect(R"(FAIL: only \+0 counts \(\+0\.0 deg\): check the encoder's supply)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(\[5/6\] motors)")) << check.screen();
  check.type("n");
  EXPECT_EQ(check.exit_code(), 1) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(pitch motor +SKIP)"))) << check.screen();
  EXPECT_EQ(rig.board.log().find("board state running"), std::string::npos) << "a motor was armed";
}

// A board played by the test on a pty, as the K64F after a fault reset: Status, FaultReport and
// Diagnostics every 100 ms, a Measurement every 20 ms, with the pitch angle and the decoder's error
// counter set by the test.
class PlayedBoard {
 public:
  PlayedBoard() {
    fd_ = posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd_ < 0 || grantpt(fd_) != 0 || unlockpt(fd_) != 0) return;
    device_ = ptsname(fd_);
    thread_ = std::thread([this] { play(); });
  }
  ~PlayedBoard() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (fd_ >= 0) close(fd_);
  }
  const std::string& device() const { return device_; }
  std::atomic<float> theta{0};
  std::atomic<std::uint32_t> encoder_errors{0};

 private:
  void send(proto::Message m) {
    m.seq = seq_++;
    std::uint8_t frame[proto::kMaxFrame];
    const std::size_t n = proto::encode_frame(m, frame, sizeof frame);
    if (write(fd_, frame, n) != ssize_t(n)) return;  // nobody reading yet: the frame is lost, as on a real link
  }
  void play() {
    for (int tick = 0; !stop_; ++tick) {
      proto::Message m{};
      m.id = proto::MsgId::measurement;
      m.measurement = {std::uint32_t(tick), theta.load(), 0.0f, 0.0f, 0.0f};
      send(m);
      if (tick % 5 == 0) {
        m.id = proto::MsgId::status;
        m.status = {proto::BoardState::disarmed, proto::Mode::host_control, proto::Fault::none, 0, 0, 0};
        send(m);
        m.id = proto::MsgId::fault_report;
        m.fault_report = {3, 1u << 25, 1u << 30, 0, 0, 0x00002F41u, 0x00002F2Du, 0x61000000u, 1};
        send(m);
        m.id = proto::MsgId::diagnostics;
        m.diagnostics = {encoder_errors.load(), 0, 0, 0, 0};
        send(m);
      }
      std::uint8_t from_host[256];
      while (read(fd_, from_host, sizeof from_host) > 0) {  // heartbeats and disarms: read, as a board does
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  int fd_ = -1;
  std::string device_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::uint16_t seq_ = 0;
};

TEST(BoardCheck, TheBoardsFaultRecordAndIllegalTransitionsAreShownInWords) {
  PlayedBoard board;
  ASSERT_FALSE(board.device().empty());
  Terminal check({"board", "check", "--port", board.device()});
  ASSERT_TRUE(check.expect(R"(board counters: 0 encoder errors, 0 tick overruns)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(WARN: the board was reset by a fault: HardFault \(exception 3\) at pc 0x00002F41)")) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(CFSR 0x02000000 \[DIVBYZERO\], HFSR 0x40000000 \[FORCED\])")))
      << check.screen();
  ASSERT_TRUE(check.expect(R"(\[3/6\] pitch encoder)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(pitch +\+0 counts)")) << check.screen();  // the check has its start
  board.encoder_errors = 7;  // noise on the lines while the axis moves
  board.theta = float(20 * 3.14159265358979 / 180);
  ASSERT_TRUE(check.expect(R"(pitch +\+22[78] counts)")) << check.screen();
  check.type("\r");
  ASSERT_TRUE(check.expect(R"(FAIL: \+22[78] counts, but 7 illegal transitions \(both pins changed at once\))")) << check.screen();
  ASSERT_TRUE(check.expect(R"(\[4/6\] yaw encoder)")) << check.screen();
  check.type("q");
  EXPECT_EQ(check.exit_code(), 3) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(fault record +WARN)"))) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(pitch encoder +FAIL)"))) << check.screen();
}

TEST(BoardCheck, RunsAtAFastBaudRateAndAKeyAtAPromptAborts) {
  Rig rig("check-fast");
  ASSERT_NO_FATAL_FAILURE(start(rig));
  Terminal check({"board", "check", "--port", rig.board.link(), "--baud", "500000"});
  ASSERT_TRUE(check.expect(R"(on .*board\.pty at 500000 baud)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(PASS: protocol version 2)")) << check.screen();
  ASSERT_TRUE(check.expect(R"(\[3/6\] pitch encoder)")) << check.screen();
  check.type("q");
  EXPECT_EQ(check.exit_code(), 3) << check.screen();
  EXPECT_TRUE(std::regex_search(check.screen(), std::regex(R"(pitch encoder +-)"))) << check.screen();
}

TEST(BoardCheck, BadInputIsRefusedWithExitCode2) {
  const std::string dir = test::make_test_dir("check-input");
  test::Process baud({"board", "check", "--port", "/dev/null", "--baud", "460800"}, dir, "baud");
  ASSERT_TRUE(baud.wait(20));
  EXPECT_EQ(baud.exit_code(), 2);
  EXPECT_NE(baud.err().find("--baud 460800: not a rate"), std::string::npos) << baud.err();
  test::Process missing({"board", "check", "--port", dir + "/no-such-device"}, dir, "missing");
  ASSERT_TRUE(missing.wait(20));
  EXPECT_EQ(missing.exit_code(), 2);
  EXPECT_NE(missing.err().find("cannot open " + dir + "/no-such-device"), std::string::npos) << missing.err();
  test::Process duty({"board", "check", "--port", "/dev/null", "--duty", "40"}, dir, "duty");
  ASSERT_TRUE(duty.wait(20));
  EXPECT_NE(duty.exit_code(), 0);
}

}  // namespace
}  // namespace heli
