// Bringing up a real board: the baud rates the link accepts end to end (gateway, sim, the serial
// device itself).
#include <asm/termbits.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/ioctl.h>

#include <cstdlib>

#include "heli/gateway/command_due.hpp"
#include "heli/gateway/gateway.hpp"
#include "process_support.hpp"

namespace heli {
namespace {

using test::Process;

TEST(BoardBaud, GatewayRefusesARateTheUsbBridgeCannotMake) {
  const std::string dir = test::make_test_dir("baud-gateway");
  Process gateway({"gateway", "--port", "/dev/null", "--baud", "460800", "--domain", "140"}, dir, "gateway");
  ASSERT_TRUE(gateway.wait(20));
  EXPECT_EQ(gateway.exit_code(), 2);
  EXPECT_NE(gateway.err().find("--baud 460800: not a rate the board's USB-serial bridge (OpenSDA) reproduces"),
            std::string::npos)
      << gateway.err();
  EXPECT_NE(gateway.err().find("115200, 230400, 250000, 500000 or 1000000"), std::string::npos);
}

TEST(BoardBaud, SimRefusesItBeforeStartingAnything) {
  const std::string dir = test::make_test_dir("baud-sim");
  Process sim({"sim", "--rig", "virtual", "--baud", "921600", "--domain", "141", "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(20));
  EXPECT_EQ(sim.exit_code(), 2);
  EXPECT_NE(sim.err().find("--baud 921600: not a rate"), std::string::npos) << sim.err();
  EXPECT_FALSE(std::filesystem::exists(dir + "/run")) << "a run was started";
}

TEST(BoardBaud, EveryAcceptedRateIsSetOnTheDeviceEvenWithoutATermiosConstant) {
  const int master = posix_openpt(O_RDWR | O_NOCTTY);
  ASSERT_GE(master, 0);
  ASSERT_EQ(grantpt(master), 0);
  ASSERT_EQ(unlockpt(master), 0);
  const std::string slave = ptsname(master);
  for (const int baud : {115200, 230400, 250000, 500000, 1000000}) {
    std::string error;
    const int fd = open_serial(slave, baud, error);
    ASSERT_GE(fd, 0) << baud << ": " << error;
    termios2 t{};
    ASSERT_EQ(ioctl(fd, TCGETS2, &t), 0);
    EXPECT_EQ(t.c_ospeed, speed_t(baud));
    EXPECT_EQ(t.c_ispeed, speed_t(baud));
    EXPECT_EQ(t.c_cflag & CSIZE, tcflag_t(CS8));
    EXPECT_EQ(t.c_lflag & ICANON, tcflag_t(0));
    ::close(fd);
  }
  std::string error;
  EXPECT_LT(open_serial(slave, 460800, error), 0);
  EXPECT_NE(error.find("8.5 %"), std::string::npos) << error;
  ::close(master);
}

TEST(BoardFault, TheRecordIsDescribedWithTheRegisterBitsByName) {
  const proto::FaultReport r{3, (1u << 17) | (1u << 25), 1u << 30, 0, 0, 0x00001234u, 0xFFFFFFF9u, 0x61000000u, 2};
  const std::string text = describe_fault(r);
  EXPECT_NE(text.find("HardFault (exception 3) at pc 0x00001234"), std::string::npos) << text;
  EXPECT_NE(text.find("CFSR 0x02020000 [INVSTATE DIVBYZERO]"), std::string::npos) << text;
  EXPECT_NE(text.find("HFSR 0x40000000 [FORCED]"), std::string::npos) << text;
  EXPECT_NE(text.find("2 fault reset(s) since power-on"), std::string::npos) << text;
  EXPECT_NE(describe_fault({2, 0, 0, 0, 0, 0, 0, 0, 1}).find("NMI"), std::string::npos);
  EXPECT_NE(describe_fault({16 + 61, 0, 0, 0, 0, 0, 0, 0, 1}).find("unexpected interrupt"), std::string::npos);
}

TEST(BoardDiagnostics, TheGatewaySaysWhichCounterGrew) {
  EXPECT_EQ(diagnostics_growth({1, 2, 3, 4, 5}, {1, 2, 3, 4, 5}), "");
  EXPECT_EQ(diagnostics_growth({1, 2, 3, 4, 5}, {1, 5, 3, 5, 5}), "+3 tick overruns, +1 frames out dropped");
  EXPECT_EQ(diagnostics_growth({0, 0, 0, 0, 0}, {7, 0, 2, 0, 0}), "+7 encoder errors (illegal quadrature transitions), +2 bytes in dropped");
  EXPECT_EQ(diagnostics_growth({0, 0, 0, 0, 1}, {0, 0, 0, 0, 4}), "+3 samples flown on the plan (their command was missing)");
  EXPECT_EQ(diagnostics_growth({9, 9, 9, 9, 9}, {0, 0, 0, 0, 0}), "") << "a restarted board counts from 0";
}

// The controller's silence is timed from the oldest measurement it has not answered, so a board
// that sends nothing is owed nothing, and a controller lagging by samples is timed from the
// first one it owes, not from the newest.
TEST(CommandDue, TimesTheOldestMeasurementWithoutItsCommand) {
  CommandDue due;
  EXPECT_EQ(due.waited(5.0), 0.0) << "nothing published, nothing owed";
  EXPECT_EQ(due.oldest(), -1);
  due.published(0, 0.00);
  EXPECT_DOUBLE_EQ(due.waited(0.12), 0.12);
  due.answered(0);
  EXPECT_EQ(due.waited(10.0), 0.0) << "a paused board owes the controller nothing to answer";
  due.published(1, 0.05);
  due.published(2, 0.10);
  due.published(3, 0.15);
  due.answered(1);
  EXPECT_EQ(due.oldest(), 2);
  EXPECT_DOUBLE_EQ(due.waited(0.30), 0.20) << "timed from measurement 2, not from 3";
  due.answered(0);  // a late command for an answered sample changes nothing
  EXPECT_EQ(due.oldest(), 2);
  due.resumed(1.00);  // the gateway itself stalled until t = 1 s
  EXPECT_NEAR(due.waited(1.05), 0.05, 1e-12);
  due.answered(7);  // a command answers every measurement up to its k
  EXPECT_EQ(due.oldest(), -1);
  due.published(8, 1.10);
  due.clear();  // re-armed
  EXPECT_EQ(due.waited(2.0), 0.0);
}

TEST(CommandDue, KeepsTheOldestOf256Unanswered) {
  CommandDue due;
  for (long k = 0; k < 300; ++k) due.published(k, 0.002 * double(k));
  EXPECT_EQ(due.oldest(), 300 - 256);
  due.answered(298);
  EXPECT_EQ(due.oldest(), 299);
  EXPECT_DOUBLE_EQ(due.waited(1.0), 1.0 - 0.002 * 299);
}

}  // namespace
}  // namespace heli
