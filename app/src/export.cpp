#include "export.hpp"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <vector>

#include "heli/common/topics.hpp"

namespace heli {
namespace {

std::vector<std::string> split_line(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  for (std::string cell; std::getline(s, cell, ',');) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

// One recorded topic: its columns, and its rows by time (text kept as written: no rounding).
struct Topic {
  std::string name;
  std::vector<std::string> columns;
  std::map<double, std::vector<std::string>> rows;
};

bool read_topic(const std::string& path, const std::string& name, Topic& topic) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return false;
  topic.name = name;
  topic.columns = split_line(line);
  std::size_t stamp = topic.columns.size();
  for (std::size_t i = 0; i < topic.columns.size(); ++i)
    if (topic.columns[i] == "stamp") stamp = i;
  if (stamp == topic.columns.size()) return false;  // no time column (link_status)
  while (std::getline(in, line)) {
    std::vector<std::string> cells = split_line(line);
    if (cells.size() != topic.columns.size()) continue;  // a torn last line
    topic.rows.emplace(std::stod(cells[stamp]), std::move(cells));
  }
  return true;
}

}  // namespace

int export_wide(const std::string& dir, const std::string& file) {
  std::vector<Topic> recorded;
  std::vector<std::string> skipped;
  topics::for_each_data_topic([&](auto t) {
    const std::string topic = std::string(topics::Traits<typename decltype(t)::type>::name).substr(5);
    const std::string path = dir + "/" + topic + ".csv";
    if (!std::filesystem::exists(path)) return;
    Topic read;
    if (read_topic(path, topic, read)) recorded.push_back(std::move(read));
    else skipped.push_back(topic);
  });
  if (recorded.empty()) {
    std::cerr << "heli export: " << dir << " holds no recorded topic with a stamp (not a run folder of heli sim or heli "
              << "monitor --record)\n";
    return 2;
  }
  std::ofstream out(file);
  if (!out) {
    std::cerr << "heli export: --wide " << file << ": cannot write this file\n";
    return 2;
  }
  std::set<double> times;
  for (const Topic& t : recorded)
    for (const auto& row : t.rows) times.insert(row.first);
  out << "time";
  for (const Topic& t : recorded)
    for (const std::string& c : t.columns) out << ',' << t.name << '/' << c;
  out << '\n';
  for (double time : times) {
    std::ostringstream row;
    row.precision(17);
    row << time;
    for (const Topic& t : recorded) {
      auto it = t.rows.find(time);
      for (std::size_t c = 0; c < t.columns.size(); ++c) row << ',' << (it == t.rows.end() ? "" : it->second[c]);
    }
    out << row.str() << '\n';
  }
  if (!out.flush()) {
    std::cerr << "heli export: --wide " << file << ": write failed\n";
    return 2;
  }
  std::cout << "export: " << file << ": " << times.size() << " rows on one time column from";
  for (const Topic& t : recorded) std::cout << ' ' << t.name;
  if (!skipped.empty()) {
    std::cout << " (without a stamp, left out:";
    for (const std::string& s : skipped) std::cout << ' ' << s;
    std::cout << ")";
  }
  std::cout << "\n";
  return 0;
}

}  // namespace heli
