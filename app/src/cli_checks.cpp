#include "cli_checks.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <system_error>

#include "heli/common/node.hpp"
#include "heli/common/realtime.hpp"
#include "heli/common/topics.hpp"

namespace heli {

std::vector<std::string> split_list(const std::string& text, char by, bool skip_empty) {
  std::vector<std::string> parts;
  std::string::size_type from = 0;
  for (;;) {
    const auto to = text.find(by, from);
    std::string part = text.substr(from, to == std::string::npos ? std::string::npos : to - from);
    if (!skip_empty || !part.empty()) parts.push_back(std::move(part));
    if (to == std::string::npos) return parts;
    from = to + 1;
  }
}

CLI::Validator finite_range(double lo, double hi) {
  std::ostringstream range;
  range << "[" << lo << " - " << hi << "]";
  return CLI::Validator(
      [lo, hi, text = range.str()](std::string& value) -> std::string {
        double x = 0;
        if (!CLI::detail::lexical_cast(value, x) || !std::isfinite(x)) return "Value " + value + " is not a finite number";
        if (x < lo || x > hi) return "Value " + value + " not in range " + text;
        return "";
      },
      "FLOAT in " + range.str());
}

CLI::Validator cpu_list() {
  return CLI::Validator(
      [](std::string& value) -> std::string {
        const int online = online_cpus();
        if (parse_cpu_list(value, online)) return "";
        return "not CPUs of this machine (0.." + std::to_string(online - 1) + ") as taskset lists them: 0, 0,1 or 0-1";
      },
      "LIST");
}

std::string record_folder_problem(const std::string& path, bool overwrite) {
  if (path.empty()) return "";  // no recording, or heli sim's new heli-runs/<date-time>
  std::filesystem::path folder(path);
  const bool one_file = folder.extension() == ".mcap";
  if (one_file) folder = folder.parent_path();
  const std::filesystem::path recording = one_file ? std::filesystem::path(path) : folder / "run.mcap";
  std::error_code ec;
  if (!folder.empty()) {
    std::filesystem::create_directories(folder, ec);  // the recorder would create it anyway
    if (ec) return "cannot create the folder " + folder.string() + ": " + ec.message();
    if (!std::filesystem::is_directory(folder)) return folder.string() + " is not a folder";
  }
  if (!overwrite && std::filesystem::exists(recording, ec))
    return "already holds a recording (" + recording.string() + "): give another folder, or --overwrite to replace it";
  return "";
}

std::string bind_address_problem(const std::string& address) {
  unsigned char bytes[16];
  if (address == "localhost" || inet_pton(AF_INET, address.c_str(), bytes) == 1 ||
      inet_pton(AF_INET6, address.c_str(), bytes) == 1)
    return "";
  return "not a numeric IPv4 or IPv6 address (e.g. 127.0.0.1, 0.0.0.0, ::1)";
}

namespace {

// The first of `names` that is not among `known`: "'x' is not a heli WHAT (one of a, b)", or "".
std::string first_unknown(const std::vector<std::string>& names, const std::vector<std::string>& known, const char* what) {
  for (const std::string& name : names) {
    if (std::find(known.begin(), known.end(), name) != known.end()) continue;
    std::string list;
    for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
    return "'" + name + "' is not a heli " + what + " (one of " + list + ")";
  }
  return "";
}

}  // namespace

std::string unknown_node(const std::vector<std::string>& names, const std::string& self) {
  if (std::find(names.begin(), names.end(), self) != names.end()) return "the " + self + " cannot wait for itself";
  return first_unknown(names, {std::begin(kNodeNames), std::end(kNodeNames)}, "node");
}

std::string unknown_topic(const std::vector<std::string>& names) {
  std::vector<std::string> known;
  topics::for_each_data_topic([&](auto topic) {
    known.push_back(std::string(topics::Traits<typename decltype(topic)::type>::name).substr(5));  // without "heli/"
  });
  return first_unknown(names, known, "topic");
}

}  // namespace heli
