#include "heli/monitor/csv_format.hpp"

#include <array>
#include <charconv>
#include <sstream>

#include "heli/common/topics.hpp"

namespace heli {
namespace {

// Writes values comma-separated, each as the shortest text that reads back as the same value
// (std::to_chars: exact, and several times cheaper than an ostream at 17 digits). The row goes
// to the stream in one write.
class Row {
 public:
  explicit Row(std::ostream& out) : out_(out) {}
  ~Row() {
    put('\n');
    out_.write(text_.data(), std::streamsize(size_));
  }
  template <class T>
  Row& operator<<(const T& v) {
    if (!first_) put(',');
    first_ = false;
    if (text_.size() - size_ < kLongestValue) spill();
    // '+' prints octets and bools as numbers
    size_ = std::size_t(std::to_chars(text_.data() + size_, text_.data() + text_.size(), +v).ptr - text_.data());
    return *this;
  }
  template <class T, std::size_t N>
  Row& operator<<(const std::array<T, N>& a) {
    for (const T& v : a) *this << v;
    return *this;
  }

 private:
  static constexpr std::size_t kLongestValue = 32;  // "-2.2250738585072014e-308" is 24
  void put(char c) {
    if (size_ == text_.size()) spill();
    text_[size_++] = c;
  }
  void spill() {
    out_.write(text_.data(), std::streamsize(size_));
    size_ = 0;
  }
  std::ostream& out_;
  std::array<char, 512> text_;
  std::size_t size_ = 0;
  bool first_ = true;
};

}  // namespace

void write_csv_header(std::ostream& o, const msg::Measurement&) { o << "k,epoch,stamp,theta,psi,vm_pitch,vm_yaw\n"; }
void write_csv_row(std::ostream& o, const msg::Measurement& m) {
  Row(o) << m.k() << m.epoch() << m.stamp() << m.theta() << m.psi() << m.vm_pitch() << m.vm_yaw();
}

void write_csv_header(std::ostream& o, const msg::StateEstimate&) {
  o << "k,epoch,stamp,theta,psi,theta_dot,psi_dot,innovation_theta,innovation_psi,u_applied_0,u_applied_1,missed\n";
}
void write_csv_row(std::ostream& o, const msg::StateEstimate& m) {
  Row(o) << m.k() << m.epoch() << m.stamp() << m.theta() << m.psi() << m.theta_dot() << m.psi_dot()
         << m.innovation_theta() << m.innovation_psi() << m.u_applied() << m.missed();
}

void write_csv_header(std::ostream& o, const msg::ActuatorCommand&) {
  o << "k,epoch,stamp,vm_pitch,vm_yaw,du_pitch,du_yaw,xi_0,xi_1,xi_2,xi_3,xi_4,xi_5,u_prev_0,u_prev_1,"
       "setpoint_0,setpoint_1,qp_status,held,controller\n";
}
void write_csv_row(std::ostream& o, const msg::ActuatorCommand& m) {
  Row(o) << m.k() << m.epoch() << m.stamp() << m.vm_pitch() << m.vm_yaw() << m.du_pitch() << m.du_yaw() << m.xi() << m.u_prev()
         << m.setpoint() << m.qp_status() << m.held() << m.controller();
}

void write_csv_header(std::ostream& o, const msg::ControllerStatus&) {
  o << "k,stamp,qp_status,held,iterations,solve_time,cost,active_lower,active_upper\n";
}
void write_csv_row(std::ostream& o, const msg::ControllerStatus& m) {
  Row(o) << m.k() << m.stamp() << m.qp_status() << m.held() << m.iterations() << m.solve_time() << m.cost()
         << m.active_lower() << m.active_upper();
}

void write_csv_header(std::ostream& o, const msg::PlantTruth&) {
  o << "k,stamp,theta,psi,theta_dot,psi_dot,vm_pitch,vm_yaw,failsafe,command_latency,epoch,commands_clipped,"
       "commands_rejected,controller\n";
}
void write_csv_row(std::ostream& o, const msg::PlantTruth& m) {
  Row(o) << m.k() << m.stamp() << m.theta() << m.psi() << m.theta_dot() << m.psi_dot() << m.vm_pitch() << m.vm_yaw()
         << m.failsafe() << m.command_latency() << m.epoch() << m.commands_clipped() << m.commands_rejected() << m.controller();
}

void write_csv_header(std::ostream& o, const msg::BoardTelemetry&) {
  o << "k,stamp,theta,psi,theta_dot,psi_dot,vm_pitch,vm_yaw,du_pitch,du_yaw,qp_status,iterations,solve_time\n";
}
void write_csv_row(std::ostream& o, const msg::BoardTelemetry& m) {
  Row(o) << m.k() << m.stamp() << m.theta() << m.psi() << m.theta_dot() << m.psi_dot() << m.vm_pitch() << m.vm_yaw()
         << m.du_pitch() << m.du_yaw() << m.qp_status() << m.iterations() << m.solve_time();
}

void write_csv_header(std::ostream& o, const msg::LinkStatus&) {
  o << "connected,board_state,board_mode,board_fault,frames_ok,frames_bad,sequence_gaps,board_frames_bad,reconnects,board_plan_samples\n";
}
void write_csv_row(std::ostream& o, const msg::LinkStatus& m) {
  Row(o) << m.connected() << m.board_state() << m.board_mode() << m.board_fault() << m.frames_ok() << m.frames_bad()
         << m.sequence_gaps() << m.board_frames_bad() << m.reconnects() << m.board_plan_samples();
}

void write_csv_header(std::ostream& o, const msg::SetPoint&) { o << "stamp,theta,psi,index,count\n"; }
void write_csv_row(std::ostream& o, const msg::SetPoint& m) {
  Row(o) << m.stamp() << m.theta() << m.psi() << m.index() << m.count();
}

std::string csv_unit(const std::string& c) {
  const auto starts = [&](const char* p) { return c.rfind(p, 0) == 0; };
  if (c == "k") return "sample";
  if (c == "epoch") return "id of a plant start or board arming";
  if (c == "stamp") return "s (run time)";
  if (c == "theta_dot" || c == "psi_dot" || c == "xi_2" || c == "xi_3") return "rad/s";
  if (c == "theta" || c == "psi" || starts("innovation_") || starts("setpoint_") || c == "xi_0" || c == "xi_1" ||
      c == "xi_4" || c == "xi_5")
    return "rad";
  if (starts("du_")) return "%/sample";
  if (starts("vm_") || starts("u_applied_") || starts("u_prev_")) return "%";
  if (c == "solve_time" || c == "command_latency") return "s";
  if (c == "qp_status") return "0 optimal, 1 iteration limit, 2 infeasible, 3 not configured";
  if (c == "held" || c == "failsafe" || c == "connected") return "0 no, 1 yes";
  if (c == "controller") return "1 primary, 2 hot standby (plant_truth: 0 none yet)";
  if (c == "board_state") return "0 disarmed, 1 armed, 2 running, 3 failsafe";
  if (c == "board_mode") return "0 host control, 1 on-board MPC, 2 motor test";
  if (c == "board_fault") return "0 none, 1 link lost, 2 not finite, 3 solver, 4 host disarm, 5 watchdog";
  if (c == "cost") return "QP cost (dimensionless)";
  return "count";
}

std::string csv_units_yaml() {
  std::ostringstream out;
  out << "# Units of the CSV columns of this folder (heli monitor --record), per file and column.\n";
  topics::for_each_data_topic([&](auto topic) {
    using T = typename decltype(topic)::type;
    const std::string name = topics::Traits<T>::name;
    std::ostringstream header;
    write_csv_header(header, T{});
    std::istringstream columns(header.str());
    out << name.substr(name.find('/') + 1) << ".csv:\n";
    for (std::string column; std::getline(columns, column, ',');) {
      if (!column.empty() && column.back() == '\n') column.pop_back();
      out << "  " << column << ": \"" << csv_unit(column) << "\"\n";
    }
  });
  return out.str();
}

}  // namespace heli
