#include "heli/monitor/topic_tools.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <iostream>
#include <sstream>
#include <vector>

#include "heli/common/node.hpp"
#include "heli/monitor/csv_format.hpp"
#include "heli/monitor/discovery.hpp"

namespace heli {
namespace {

constexpr double kWaitSlice = 0.1;  // s: how often a waiting tool looks at its stop flag

// Calls f(TopicType<T>{}) for the data topic named `topic` (full name).
template <class F>
void with_topic(const std::string& topic, F&& f) {
  topics::for_each_data_topic([&](auto t) {
    if (topic == topics::Traits<typename decltype(t)::type>::name) f(t);
  });
}

// The fields of a sample as (name, value) from its CSV layout (the recorder's columns).
template <class T>
std::vector<std::pair<std::string, std::string>> fields_of(const T& sample) {
  std::ostringstream header, row;
  write_csv_header(header, sample);
  write_csv_row(row, sample);
  std::istringstream names(header.str()), values(row.str());
  std::vector<std::pair<std::string, std::string>> out;
  std::string name, value;
  while (std::getline(names, name, ',') && std::getline(values, value, ',')) {
    if (!name.empty() && name.back() == '\n') name.pop_back();
    if (!value.empty() && value.back() == '\n') value.pop_back();
    out.emplace_back(name, value);
  }
  return out;
}

// JSON has no nan or inf: those are null.
std::string json_number(const std::string& v) {
  const double x = std::strtod(v.c_str(), nullptr);
  return std::isfinite(x) ? v : "null";
}

template <class T>
void print_sample(const T& sample, EchoFormat format, bool first) {
  std::ostringstream out;
  if (format == EchoFormat::csv) {
    if (first) write_csv_header(out, sample);
    write_csv_row(out, sample);
  } else if (format == EchoFormat::json) {
    out << '{';
    bool comma = false;
    for (const auto& [name, value] : fields_of(sample)) {
      out << (comma ? ", " : "") << '"' << name << "\": " << json_number(value);
      comma = true;
    }
    out << "}\n";
  } else {
    if (!first) out << "---\n";
    for (const auto& [name, value] : fields_of(sample)) out << name << ": " << value << '\n';
  }
  std::cout << out.str() << std::flush;
}

template <class T>
int echo(const Config& config, const EchoOptions& options) {
  Waiter waiter;  // before the participant, whose reader notifies it until it is deleted
  Participant dds(config.dds, "echo");
  Reader<T> reader = dds.reader<T>(ReaderHistory::all);
  reader.notify(waiter);
  long printed = 0;
  T sample;
  while (!stop_requested()) {
    while (reader.take(sample)) {
      print_sample(sample, options.format, printed == 0);
      if (++printed == options.count) return 0;
    }
    waiter.wait(kWaitSlice);
  }
  return 0;
}

struct IntervalStats {
  double rate = 0, min = 0, max = 0, std_dev = 0;
  std::size_t n = 0;
};

IntervalStats stats_of(const std::deque<double>& intervals) {
  IntervalStats s;
  s.n = intervals.size();
  if (s.n == 0) return s;
  double sum = 0, sum2 = 0;
  s.min = s.max = intervals.front();
  for (double d : intervals) {
    sum += d;
    sum2 += d * d;
    s.min = std::min(s.min, d);
    s.max = std::max(s.max, d);
  }
  const double mean = sum / double(s.n);
  s.rate = mean > 0 ? 1.0 / mean : 0;
  s.std_dev = std::sqrt(std::max(0.0, sum2 / double(s.n) - mean * mean));
  return s;
}

template <class T>
int hz(const Config& config, const HzOptions& options) {
  DiscoveryTracker discovery;
  Waiter waiter;  // before the participant, whose reader notifies it until it is deleted
  Participant dds(config.dds, "hz", &discovery);
  Reader<T> reader = dds.reader<T>(ReaderHistory::all);
  reader.notify(waiter);
  std::deque<double> intervals;
  double last = -1, next_print = wall_seconds() + options.period;
  long misses = 0, samples = 0;
  T sample;
  fdds::SampleInfo info;
  while (!stop_requested()) {
    const double deadline = discovery.of(options.topic).offered_deadline;
    while (reader.take(sample, info)) {
      // When it became available: a reliable reader delivers in order, so a sample received
      // after a lost one waits for the lost one's repair (and was received before it).
      const double at = std::max(last, info.reception_timestamp.seconds() + info.reception_timestamp.nanosec() * 1e-9);
      ++samples;
      if (last >= 0) {
        intervals.push_back(at - last);
        if (int(intervals.size()) > options.window) intervals.pop_front();
        misses += deadline > 0 && at - last > deadline;
      }
      last = at;
    }
    if (wall_seconds() >= next_print) {
      next_print += options.period;
      const IntervalStats s = stats_of(intervals);
      char line[256];
      if (s.n == 0)
        std::snprintf(line, sizeof line, "%s: no samples yet (%ld received)\n", options.topic.c_str(), samples);
      else
        std::snprintf(line, sizeof line,
                      "%s: %.3f Hz  min %.4f s  max %.4f s  std dev %.5f s  window %zu  deadline %s: %ld missed\n",
                      options.topic.c_str(), s.rate, s.min, s.max, s.std_dev, s.n,
                      deadline > 0 ? (std::to_string(int(std::lround(deadline * 1000))) + " ms").c_str() : "none", misses);
      std::cout << line << std::flush;
    }
    waiter.wait(kWaitSlice);
  }
  return 0;
}

std::string short_name(const std::string& participant) {
  return participant.rfind("heli_", 0) == 0 ? participant.substr(5) : participant;
}

}  // namespace

std::string data_topic_named(const std::string& name) {
  std::string found;
  topics::for_each_data_topic([&](auto t) {
    const std::string topic = topics::Traits<typename decltype(t)::type>::name;
    if (name == topic || "heli/" + name == topic) found = topic;
  });
  return found;
}

std::string data_topic_list() {
  std::string out;
  topics::for_each_data_topic([&](auto t) {
    out += (out.empty() ? "" : ", ") + std::string(topics::Traits<typename decltype(t)::type>::name).substr(5);
  });
  return out;
}

int run_topics(const Config& config, double wait_s) {
  DiscoveryTracker discovery;
  Participant dds(config.dds, "topics", &discovery);
  wait_until([] { return false; }, wait_s);  // discovery needs its time; Ctrl-C ends the wait
  std::ostringstream out;
  int shown = 0;
  for (const auto& [topic, t] : discovery.topics()) {
    if (topic.rfind("heli/", 0) != 0 || (t.writers.empty() && t.readers.empty())) continue;
    ++shown;
    const std::string type = !t.writers.empty() ? t.writers.front().type : t.readers.front().type;
    out << topic << "  " << type << '\n';
    const auto list = [&](const char* what, const std::vector<DiscoveryTracker::Endpoint>& endpoints) {
      out << "  " << what << ' ' << endpoints.size() << (endpoints.empty() ? "" : ":") << '\n';
      for (const auto& e : endpoints) out << "    " << short_name(e.participant) << "  [" << e.qos << "]\n";
    };
    list("writers", t.writers);
    list("readers", t.readers);
  }
  std::cout << out.str();
  if (shown > 0) return 0;
  std::cerr << "heli topics: no heli topic on domain " << config.dds.domain << " within " << wait_s << " s\n";
  return 1;
}

int run_echo(const Config& config, const EchoOptions& options) {
  int code = 2;
  with_topic(options.topic, [&](auto t) { code = echo<typename decltype(t)::type>(config, options); });
  return code;
}

int run_hz(const Config& config, const HzOptions& options) {
  int code = 2;
  with_topic(options.topic, [&](auto t) { code = hz<typename decltype(t)::type>(config, options); });
  return code;
}

}  // namespace heli
