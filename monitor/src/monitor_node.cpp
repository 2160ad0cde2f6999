#include "heli/monitor/monitor_node.hpp"

#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <vector>

#include "heli/common/node.hpp"
#include "heli/monitor/csv_format.hpp"

namespace heli {
namespace {

using topics::NodeStateValue;

// The part of a monitored topic that does not depend on its type.
class Channel {
 public:
  virtual ~Channel() = default;
  virtual int poll() = 0;  // takes all pending samples; returns how many
  virtual int writers() const = 0;
  virtual std::string latest() const = 0;
  virtual const char* name() const = 0;
  virtual void flush() = 0;
  long total = 0;
  long counted_at_last_report = 0;
};

template <class T>
class TypedChannel : public Channel {
 public:
  TypedChannel(Participant& dds, const std::string& record_dir) : reader_(dds.reader<T>(ReaderHistory::all)) {
    if (record_dir.empty()) return;
    std::string file = topics::Traits<T>::name;
    path_ = record_dir + "/" + file.substr(file.find('/') + 1) + ".csv";
  }

  int poll() override {
    int n = 0;
    while (reader_.take(sample_)) {
      ++n;
      has_sample_ = true;
      if (!path_.empty()) record(sample_);
    }
    total += n;
    return n;
  }
  int writers() const override { return reader_.matched(); }
  const char* name() const override { return topics::Traits<T>::name; }
  void flush() override {
    if (csv_.is_open()) csv_.flush();
  }

  // The file appears with the topic's first sample: a run folder lists what was published.
  void record(const T& sample) {
    if (!csv_.is_open()) {
      csv_.open(path_);
      if (!csv_) throw std::runtime_error("cannot write " + path_);
      write_csv_header(csv_, sample);
    }
    write_csv_row(csv_, sample);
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
  mutable Reader<T> reader_;
  T sample_;
  bool has_sample_ = false;
  std::string path_;
  std::ofstream csv_;
};

class MonitorNode {
 public:
  MonitorNode(const Config& config, const MonitorOptions& options)
      : config_(config),
        options_(options),
        name_(options.record_dir.empty() ? "monitor" : "recorder"),
        log_(node_logger(name_)),
        dds_(config.domain, name_),
        lifecycle_(dds_, name_, log_),
        peers_(dds_) {
    if (!options.record_dir.empty()) std::filesystem::create_directories(options.record_dir);
    channels_.push_back(std::make_unique<TypedChannel<msg::Measurement>>(dds_, options.record_dir));
    channels_.push_back(std::make_unique<TypedChannel<msg::StateEstimate>>(dds_, options.record_dir));
    channels_.push_back(std::make_unique<TypedChannel<msg::ActuatorCommand>>(dds_, options.record_dir));
    channels_.push_back(std::make_unique<TypedChannel<msg::ControllerStatus>>(dds_, options.record_dir));
    channels_.push_back(std::make_unique<TypedChannel<msg::PlantTruth>>(dds_, options.record_dir));
    channels_.push_back(std::make_unique<TypedChannel<msg::BoardTelemetry>>(dds_, options.record_dir));
    channels_.push_back(std::make_unique<TypedChannel<msg::LinkStatus>>(dds_, options.record_dir));
    channels_.push_back(std::make_unique<TypedChannel<msg::SetPoint>>(dds_, options.record_dir));
  }

  int run() {
    if (!options_.wait_for_topics.empty() && !wait_for_writers()) return stop_requested() ? 0 : 1;
    lifecycle_.set(NodeStateValue::ready, options_.record_dir.empty() ? "watching" : "recording to " + options_.record_dir);
    double next_report = wall_seconds() + options_.period, last_data = wall_seconds();
    // Polled in batches, not woken per sample: the readers keep every sample, and a wake-up per
    // sample would take CPU from the loop being watched.
    while (!stop_requested()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      if (poll_all() > 0) last_data = wall_seconds();
      if (options_.live && wall_seconds() >= next_report) {
        report();
        next_report += options_.period;
      }
      // The plant's last samples may still be in flight when it reports finished.
      if (options_.until_finished && peers_.run_finished() && wall_seconds() - last_data > 0.3)
        break;
    }
    poll_all();
    for (auto& c : channels_) c->flush();
    lifecycle_.set(NodeStateValue::finished, summary());
    return 0;
  }

 private:
  bool wait_for_writers() {
    const bool ok = wait_until(
        [&] {
          for (const std::string& topic : options_.wait_for_topics)
            if (writers_of("heli/" + topic) == 0) return false;
          return true;
        },
        options_.startup_timeout);
    if (!ok && !stop_requested()) log_->error("not every topic had a writer within {} s", options_.startup_timeout);
    return ok;
  }

  int writers_of(const std::string& topic) const {
    for (const auto& c : channels_)
      if (topic == c->name()) return c->writers();
    return 0;
  }

  int poll_all() {
    int n = 0;
    for (auto& c : channels_) n += c->poll();
    return n;
  }

  void report() {
    std::ostringstream out;
    out << "--- domain " << config_.domain << " ---\n";
    for (auto& c : channels_) {
      const double rate = double(c->total - c->counted_at_last_report) / options_.period;
      c->counted_at_last_report = c->total;
      char line[96];
      std::snprintf(line, sizeof line, "%-24s writers %d  %8.1f Hz  ", c->name(), c->writers(), rate);
      out << line << c->latest() << '\n';
    }
    std::fputs(out.str().c_str(), stdout);
    std::fflush(stdout);
  }

  std::string summary() const {
    std::string s = "samples:";
    for (const auto& c : channels_) s += std::string(" ") + c->name() + "=" + std::to_string(c->total);
    return s;
  }

  const Config& config_;
  MonitorOptions options_;
  std::string name_;
  std::shared_ptr<spdlog::logger> log_;
  Participant dds_;
  NodeLifecycle lifecycle_;
  PeerStates peers_;
  std::vector<std::unique_ptr<Channel>> channels_;
};

}  // namespace

int run_monitor_node(const Config& config, const MonitorOptions& options) {
  return MonitorNode(config, options).run();
}

}  // namespace heli
