#include "heli/monitor/monitor_node.hpp"

#include <algorithm>
#include <array>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <type_traits>
#include <utility>
#include <fstream>
#include <memory>
#include <sstream>
#include <unordered_set>
#include <vector>

#include "heli/common/node.hpp"
#include "heli/monitor/csv_format.hpp"
#include "heli/monitor/discovery.hpp"
#include "heli/monitor/live_view.hpp"
#include "heli/monitor/mcap_writer.hpp"
#include "heli/protocol/protocol.hpp"

namespace heli {
namespace {

using topics::NodeStateValue;

// CSV rows are written at least this often (MCAP chunks every 0.25 s): a recorder that is killed
// loses at most the last second.
constexpr double kFlushPeriod = 0.5;  // s

// `--record PATH`: PATH ending in ".mcap" is that MCAP file alone; any other PATH is a folder of
// CSV files plus PATH/run.mcap.
bool is_mcap_path(const std::string& path) {
  return path.size() > 5 && path.compare(path.size() - 5, 5, ".mcap") == 0;
}
std::string csv_dir_of(const std::string& record) { return is_mcap_path(record) ? std::string() : record; }
// A restarted recorder (append) keeps the file of the one before: it writes the first free of
// run.mcap, run-2.mcap, ...
std::string mcap_path_of(const std::string& record, bool append) {
  if (record.empty()) return record;
  const std::string base = is_mcap_path(record) ? record.substr(0, record.size() - 5) : record + "/run";
  std::string path = base + ".mcap";
  for (int n = 2; append && std::filesystem::exists(path); ++n) path = base + "-" + std::to_string(n) + ".mcap";
  return path;
}

std::uint64_t ns_since_1970(std::chrono::system_clock::time_point t) {
  return std::uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count());
}

// A sample's reception now, and its writer's send time.
Received received(const fdds::SampleInfo& info, double start) {
  const auto& sent = info.source_timestamp;
  return {wall_seconds() - start, ns_since_1970(std::chrono::system_clock::now()),
          std::uint64_t(sent.seconds()) * 1000000000u + sent.nanosec()};
}

template <class T, class = void>
struct HasK : std::false_type {};
template <class T>
struct HasK<T, std::void_t<decltype(std::declval<const T&>().k())>> : std::true_type {};

// The part of a monitored topic that does not depend on its type.
class Channel {
 public:
  virtual ~Channel() = default;
  // Takes all pending samples; returns how many. A gap between two samples' source times longer
  // than `deadline` (s, 0 = none) counts as a deadline miss.
  virtual int poll(double deadline) = 0;
  virtual int writers() const = 0;
  virtual std::string latest() const = 0;
  // "k=N, t=S s" of the newest sample (types with k and a stamp), else empty.
  virtual std::string progress() const = 0;
  virtual const char* name() const = 0;
  virtual void flush() = 0;
  // Also writes every sample to `mcap` (receive times in s since `start`, for types without a stamp).
  virtual void record_to(McapWriter& mcap, double start, LogTime log_time) = 0;
  long total = 0;
  long counted_at_last_report = 0;
  long deadline_misses = 0;
};

// As many rows as durable writers can resend to a recorder that restarts: a topic's writers
// (a primary and a standby controller, a restarted plant) each keep kLoopWriterDepth samples.
constexpr std::size_t kResentRows = 4 * topics::kLoopWriterDepth;

// The last `n` rows of a CSV file, each with its '\n' (never the header).
std::unordered_multiset<std::string> last_rows(const std::string& path, std::size_t n) {
  std::ifstream in(path);
  std::deque<std::string> rows;
  std::string line;
  std::getline(in, line);  // the header
  while (std::getline(in, line)) {
    rows.push_back(line + "\n");
    if (rows.size() > n) rows.pop_front();
  }
  return {rows.begin(), rows.end()};
}

// Set-points also come from other vendors' and ROS 2's tools, whose writers are volatile by
// default: a durable reader alone would not match them, and the recording would miss them.
template <class T>
constexpr bool kFromForeignTools = std::is_same_v<T, msg::SetPoint>;

template <class T>
auto channel_reader(Participant& dds) {
  if constexpr (kFromForeignTools<T>) return dds.any_durability_reader<T>(ReaderHistory::record);
  else return dds.reader<T>(ReaderHistory::record);
}

template <class T>
class TypedChannel : public Channel {
 public:
  TypedChannel(Participant& dds, const std::string& record_dir, bool append)
      : reader_(channel_reader<T>(dds)), append_(append) {
    if (csv_dir_of(record_dir).empty()) return;
    std::string file = topics::Traits<T>::name;
    path_ = record_dir + "/" + file.substr(file.find('/') + 1) + ".csv";
  }

  int poll(double deadline) override {
    int n = 0;
    fdds::SampleInfo info;
    while (reader_.take(sample_, info)) {
      ++n;
      const double sent = info.source_timestamp.seconds() + info.source_timestamp.nanosec() * 1e-9;
      if (has_sample_ && deadline > 0 && sent - last_sent_ > deadline) ++deadline_misses;
      last_sent_ = sent;
      has_sample_ = true;
      if (!path_.empty()) record(sample_);
      if (mcap_) mcap_->write(sample_, received(info, mcap_start_));
      if (observe) observe(sample_);
    }
    total += n;
    return n;
  }
  std::function<void(const T&)> observe;  // what the summary lines need from this topic
  int writers() const override { return reader_.matched(); }
  const char* name() const override { return topics::Traits<T>::name; }
  // Whole rows only, in one write: a recorder killed at any moment leaves complete lines.
  void flush() override {
    if (!csv_.is_open() || pending_.empty()) return;
    csv_.write(pending_.data(), std::streamsize(pending_.size()));
    csv_.flush();
    if (!csv_) throw std::runtime_error("cannot write " + path_);
    pending_.clear();
  }
  void record_to(McapWriter& mcap, double start, LogTime log_time) override {
    mcap_ = std::make_unique<McapTopic<T>>(mcap, log_time);
    mcap_start_ = start;
  }

  // The file appears with the topic's first sample: a run folder lists what was published. A
  // restarted recorder (append) continues the files of the run. Rows wait in `pending_` for flush().
  void record(const T& sample) {
    if (!csv_.is_open()) {
      const bool continued = append_ && std::filesystem::exists(path_) && std::filesystem::file_size(path_) > 0;
      if (continued) recorded_ = last_rows(path_, kResentRows);
      csv_.rdbuf()->pubsetbuf(nullptr, 0);  // unbuffered: flush() decides when bytes are written
      csv_.open(path_, continued ? std::ios::app : std::ios::trunc);
      if (!csv_) throw std::runtime_error("cannot write " + path_);
      std::ostringstream header;
      if (!continued) write_csv_header(header, sample);
      pending_ += header.str();
    }
    row_.str("");
    write_csv_row(row_, sample);
    const std::string row = row_.str();
    // Durable writers resend what the recorder before this one had already written.
    if (!recorded_.empty()) {
      if (auto seen = recorded_.find(row); seen != recorded_.end()) {
        recorded_.erase(seen);
        return;
      }
    }
    pending_ += row;
  }

  std::string progress() const override {
    if constexpr (HasStamp<T>::value && HasK<T>::value) {
      if (!has_sample_) return "";
      char text[64];
      std::snprintf(text, sizeof text, "k=%u, t=%.2f s", unsigned(sample_.k()), sample_.stamp());
      return text;
    }
    return "";
  }

  // "field=value ..." of the latest sample, from its CSV layout.
  std::string latest() const override {
    if (!has_sample_) return "-";
    std::ostringstream header, row;
    write_csv_header(header, sample_);
    write_csv_row(row, sample_);
    std::istringstream names(header.str()), values(row.str());
    std::string name, value, out;
    while (std::getline(names, name, ',') && std::getline(values, value, ',')) {
      if (!name.empty() && name.back() == '\n') name.pop_back();
      if (!value.empty() && value.back() == '\n') value.pop_back();
      if (value.size() > 9 && value.find('.') != std::string::npos) value = std::to_string(std::stod(value)).substr(0, 9);
      out += name + "=" + value + " ";
    }
    return out;
  }

 private:
  mutable decltype(channel_reader<T>(std::declval<Participant&>())) reader_;
  T sample_;
  bool has_sample_ = false;
  double last_sent_ = 0;
  bool append_;
  std::string path_;
  std::ofstream csv_;
  std::string pending_;
  std::ostringstream row_;  // one CSV row, its buffer kept from row to row
  std::unordered_multiset<std::string> recorded_;  // rows a restarted recorder found in its file
  std::unique_ptr<McapTopic<T>> mcap_;
  double mcap_start_ = 0;
};

// heli/node_state into the MCAP file only (it has no CSV layout and no row in the table).
class NodeStateRecorder {
 public:
  NodeStateRecorder(Participant& dds, McapWriter& mcap, double start, LogTime log_time)
      : reader_(dds.reader<msg::NodeState>(ReaderHistory::all)), topic_(mcap, log_time), start_(start) {}
  void poll() {
    fdds::SampleInfo info;
    while (reader_.take(sample_, info)) topic_.write(sample_, received(info, start_));
  }

 private:
  Reader<msg::NodeState> reader_;
  McapTopic<msg::NodeState> topic_;
  double start_;
  msg::NodeState sample_;
};

class MonitorNode {
 public:
  MonitorNode(const Config& config, const MonitorOptions& options)
      : config_(config),
        options_(options),
        name_(options.record_dir.empty() ? "monitor" : "recorder"),
        node_(config.dds, name_, &discovery_) {
    if (!csv_dir_of(options.record_dir).empty()) std::filesystem::create_directories(options.record_dir);
    topics::for_each_data_topic([&](auto topic) {
      channels_.push_back(
          std::make_unique<TypedChannel<typename decltype(topic)::type>>(node_.dds, options.record_dir, options.append));
    });
    channel<msg::StateEstimate>().observe = [this](const msg::StateEstimate& e) {
      char text[128];
      std::snprintf(text, sizeof text, "innovation theta %+.2e rad, psi %+.2e rad; rates %+.4f, %+.4f rad/s",
                    e.innovation_theta(), e.innovation_psi(), e.theta_dot(), e.psi_dot());
      estimator_line_ = text;
    };
    channel<msg::Measurement>().observe = [this](const msg::Measurement& m) { run_time_ = m.stamp(); };
    channel<msg::ActuatorCommand>().observe = [this](const msg::ActuatorCommand& c) {
      commanded_ = true;
      commanded_setpoint_ = {c.setpoint()[0], c.setpoint()[1]};
    };
    channel<msg::ControllerStatus>().observe = [this](const msg::ControllerStatus& s) {
      solve_times_[solve_count_++ % solve_times_.size()] = s.solve_time();
      ++qp_status_counts_[std::min<int>(s.qp_status(), 3)];
    };
    channel<msg::LinkStatus>().observe = [this](const msg::LinkStatus& l) {
      char text[224];
      std::snprintf(text, sizeof text, "%s, board %s (fault %s), frames ok %u bad %u, gaps %u, reconnects %u, flown on plan %u",
                    l.connected() ? "connected" : "DISCONNECTED", proto::to_string(proto::BoardState(l.board_state())),
                    proto::to_string(proto::Fault(l.board_fault())), l.frames_ok(), l.frames_bad(), l.sequence_gaps(),
                    l.reconnects(), l.board_plan_samples());
      link_line_ = text;
    };
    if (options.live) live_ = std::make_unique<LiveView>();
    if (const std::string mcap = mcap_path_of(options.record_dir, options.append); !mcap.empty()) {
      const std::filesystem::path parent = std::filesystem::path(mcap).parent_path();
      if (!parent.empty()) std::filesystem::create_directories(parent);
      const double start = wall_seconds();
      mcap_ = std::make_unique<McapWriter>(mcap);
      describe_recording();
      for (auto& c : channels_) c->record_to(*mcap_, start, options.log_time);
      node_states_ = std::make_unique<NodeStateRecorder>(node_.dds, *mcap_, start, options.log_time);
    }
    if (const std::string dir = csv_dir_of(options.record_dir); !dir.empty()) std::ofstream(dir + "/units.yaml") << csv_units_yaml();
    channel<msg::SetPoint>().observe = [this](const msg::SetPoint& s) { setpoints_.push_back(s); };
  }

  int run() {
    if (!options_.wait_for_topics.empty() && !wait_for_writers()) return stop_requested() ? 0 : 1;
    node_.lifecycle.set(NodeStateValue::ready, options_.record_dir.empty() ? "watching" : "recording to " + options_.record_dir);
    double next_report = wall_seconds() + options_.period, last_data = wall_seconds();
    double next_flush = wall_seconds() + kFlushPeriod;
    // Polled in batches, not woken per sample: the readers keep every sample, and a wake-up per
    // sample would take CPU from the loop being watched.
    while (!stop_requested()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      if (poll_all() > 0) last_data = wall_seconds();
      if (wall_seconds() >= next_flush) {
        for (auto& c : channels_) c->flush();
        next_flush = wall_seconds() + kFlushPeriod;
      }
      if (live_ && live_->quit_requested()) break;
      if (live_ && wall_seconds() >= next_report) {
        report();
        next_report += options_.period;
      }
      // The plant's last samples may still be in flight when it reports finished.
      if (options_.until_finished && node_.peers.run_finished() && wall_seconds() - last_data > 0.3)
        break;
    }
    poll_all();
    for (auto& c : channels_) c->flush();
    finish_mcap();
    node_.lifecycle.set(NodeStateValue::finished, summary());
    return 0;
  }

 private:
  bool wait_for_writers() {
    const bool ok = node_.wait_to_join(
        [&] {
          for (const std::string& topic : options_.wait_for_topics)
            if (writers_of("heli/" + topic) == 0) return false;
          return true;
        },
        options_.startup_timeout);
    if (ok || stop_requested()) return ok;
    // Matched is what recording needs; discovered-but-unmatched points at QoS or security.
    std::string missing;
    for (const std::string& topic : options_.wait_for_topics) {
      const std::string name = "heli/" + topic;
      if (writers_of(name) > 0) continue;
      const int discovered = discovery_.of(name).writers;
      missing += (missing.empty() ? "" : ", ") + name +
                 (discovered > 0 ? " (" + std::to_string(discovered) + " writer(s) discovered, none matched)" : " (no writer discovered)");
    }
    node_.log->error("not every topic had a writer within {} s: {}", options_.startup_timeout, missing);
    return ok;
  }

  template <class T>
  TypedChannel<T>& channel() {
    for (auto& c : channels_)
      if (std::string(c->name()) == topics::Traits<T>::name) return static_cast<TypedChannel<T>&>(*c);
    throw std::logic_error(std::string("no channel for ") + topics::Traits<T>::name);
  }

  int writers_of(const std::string& topic) const {
    for (const auto& c : channels_)
      if (topic == c->name()) return c->writers();
    return 0;
  }

  int poll_all() {
    int n = 0;
    for (auto& c : channels_) n += c->poll(discovery_.of(c->name()).offered_deadline);
    if (mcap_) {
      node_states_->poll();
      mcap_->poll();  // closes the chunk every 0.25 s: a killed recorder loses at most that
    }
    return n;
  }

  // The recording says what it is: a Metadata record "heli" (how to read its times, what recorded
  // it) and the effective config as an attachment; the scenario too when the run folder has it
  // (heli sim writes it there first), else the set-points received, at the end.
  void describe_recording() {
    const char* log_time = options_.log_time == LogTime::wall ? "wall" : "sim";
    mcap_->write_metadata("heli", {{"log_time", log_time},
                                   {"log_time_meaning", options_.log_time == LogTime::wall
                                                            ? "log_time: wall clock at the recorder (ns since 1970); "
                                                              "publish_time: the writer's send time; run time: stamp"
                                                            : "log_time = publish_time = stamp (run time, s -> ns)"},
                                   {"domain", std::to_string(config_.dds.domain)},
                                   {"recorder", "heli monitor --record " + options_.record_dir}});
    const std::uint64_t now = ns_since_1970(std::chrono::system_clock::now());
    mcap_->write_attachment("config.yaml", "application/yaml", describe_config(config_), now, now);
    const std::string scenario = csv_dir_of(options_.record_dir) + "/scenario.yaml";
    if (csv_dir_of(options_.record_dir).empty() || !std::filesystem::exists(scenario)) return;
    mcap_->write_attachment("scenario.yaml", "application/yaml", read_text_file(scenario), now, now);
    scenario_attached_ = true;
  }

  // The set-points received, as a scenario file (hand-sent ones, stamped 0 when "at once", too).
  void attach_received_setpoints() {
    if (scenario_attached_ || setpoints_.empty()) return;
    std::ostringstream y;
    y.precision(17);
    y << "# the set-points heli/setpoint carried during the recording\nsetpoints:\n";
    for (const msg::SetPoint& s : setpoints_) y << "  - {t: " << s.stamp() << ", theta: " << s.theta() << ", psi: " << s.psi() << "}\n";
    const std::uint64_t now = ns_since_1970(std::chrono::system_clock::now());
    mcap_->write_attachment("scenario.yaml", "application/yaml", y.str(), now, now);
  }

  void finish_mcap() {
    if (!mcap_) return;
    node_states_->poll();
    attach_received_setpoints();
    mcap_->finish();
    node_.log->info("wrote {}: {} messages in {} chunks", mcap_->path(), mcap_->message_count(), mcap_->chunk_count());
  }

  void report() {
    std::vector<TopicRow> rows;
    for (auto& c : channels_) {
      const DiscoveryTracker::Endpoints e = discovery_.of(c->name());
      rows.push_back({c->name(), c->writers(), e.readers, double(c->total - c->counted_at_last_report) / options_.period,
                      c->deadline_misses, c->latest()});
      c->counted_at_last_report = c->total;
    }
    for (TopicRow& r : rows)
      if (r.topic == topics::Traits<msg::SetPoint>::name) r.latest = setpoint_line();
    LiveSummary summary;
    summary.domain = config_.dds.domain;
    summary.nodes = node_lines();
    summary.controller = controller_line();
    summary.estimator = estimator_line_;
    summary.link = link_line_;
    live_->draw(rows, summary);
  }

  // The set-point in force (the controller's, from its newest command; without host commands the
  // schedule's entry in force at the newest measurement's time) and what the schedule holds next.
  std::string setpoint_line() const {
    if (setpoints_.empty()) return "-";
    double theta = 0, psi = 0, from = -1;
    const msg::SetPoint* next = nullptr;
    for (const msg::SetPoint& sp : setpoints_) {
      if (sp.stamp() <= run_time_ && sp.stamp() >= from) {
        from = sp.stamp();
        theta = sp.theta();
        psi = sp.psi();
      }
      if (sp.stamp() > run_time_ && (!next || sp.stamp() < next->stamp())) next = &sp;
    }
    if (commanded_) {
      theta = commanded_setpoint_[0];
      psi = commanded_setpoint_[1];
    }
    char text[256];
    int n = std::snprintf(text, sizeof text, "in force theta=%.4f psi=%.4f rad (%s); %zu received", theta, psi,
                          commanded_ ? "the controller's" : "schedule", setpoints_.size());
    if (next)
      std::snprintf(text + n, sizeof text - std::size_t(n), ", next at t=%.2f s: theta=%.4f psi=%.4f", next->stamp(),
                    next->theta(), next->psi());
    return text;
  }

  // Each node's state and reason, and how far its stream has got (a node's reason changes only
  // with its state; the k shows it is alive).
  std::vector<std::string> node_lines() {
    static const std::map<std::string, std::string> stream_of = {{"plant", topics::Traits<msg::Measurement>::name},
                                                                 {"gateway", topics::Traits<msg::Measurement>::name},
                                                                 {"estimator", topics::Traits<msg::StateEstimate>::name},
                                                                 {"controller", topics::Traits<msg::ActuatorCommand>::name}};
    std::vector<std::string> lines = node_.peers.describe();
    for (std::string& line : lines) {
      auto it = stream_of.find(line.substr(0, line.find(':')));
      if (it == stream_of.end()) continue;
      for (const auto& c : channels_)
        if (it->second == c->name() && !c->progress().empty()) line += "; now " + c->progress();
    }
    return lines;
  }

  // Solve-time statistics over the last samples, and how the QPs ended.
  std::string controller_line() const {
    const std::size_t n = std::min<std::size_t>(solve_count_, solve_times_.size());
    if (n == 0) return "";
    std::vector<double> t(solve_times_.begin(), solve_times_.begin() + long(n));
    std::sort(t.begin(), t.end());
    char text[192];
    std::snprintf(text, sizeof text,
                  "solve median %.2f us, p99 %.2f us, max %.2f us (last %zu); QPs optimal %ld, iteration limit %ld, "
                  "infeasible %ld",
                  t[n / 2] * 1e6, t[std::size_t(0.99 * double(n - 1))] * 1e6, t.back() * 1e6, n, qp_status_counts_[0],
                  qp_status_counts_[1], qp_status_counts_[2]);
    return text;
  }

  std::string summary() const {
    std::string s = "samples:";
    for (const auto& c : channels_) s += std::string(" ") + c->name() + "=" + std::to_string(c->total);
    return s;
  }

  const Config& config_;
  MonitorOptions options_;
  std::string name_;
  DiscoveryTracker discovery_;  // before node_: it must outlive the participant that calls it
  std::array<double, 256> solve_times_{};
  std::size_t solve_count_ = 0;
  long qp_status_counts_[4] = {};
  std::string estimator_line_, link_line_;
  std::vector<msg::SetPoint> setpoints_;
  double run_time_ = 0;  // s, of the newest measurement
  bool commanded_ = false;
  std::array<double, 2> commanded_setpoint_{};
  bool scenario_attached_ = false;
  std::unique_ptr<LiveView> live_;
  NodeContext node_;
  std::unique_ptr<McapWriter> mcap_;  // before the channels, which write to it
  std::unique_ptr<NodeStateRecorder> node_states_;
  std::vector<std::unique_ptr<Channel>> channels_;
};

}  // namespace

int run_monitor_node(const Config& config, const MonitorOptions& options) {
  return run_joining([&] { return MonitorNode(config, options).run(); });
}

}  // namespace heli
