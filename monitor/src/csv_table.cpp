#include "heli/monitor/csv_table.hpp"

#include <algorithm>
#include <charconv>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "heli/common/message_quote.hpp"

namespace heli {

namespace {

// One cell as a number (std::from_chars: exact, and without strtod's locale); a cut or garbled
// one (a writer killed mid-row) names the file, row and column.
double number(std::string_view cell, const std::string& path, std::size_t row, std::size_t column) {
  double x = 0;
  const auto [end, error] = std::from_chars(cell.data(), cell.data() + cell.size(), x);
  if (cell.empty() || error != std::errc{} || end != cell.data() + cell.size())
    throw std::runtime_error(path + ":" + std::to_string(row) + ": column " + std::to_string(column) + " is " +
                             message_quote(cell) + ", not a number");
  return x;
}

}  // namespace

CsvTable CsvTable::read(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  CsvTable t;
  t.path_ = path;
  std::string line, cell;
  std::vector<std::vector<double>*> order;
  if (!std::getline(in, line)) throw std::runtime_error(path + ": empty file");
  std::istringstream header(line);
  while (std::getline(header, cell, ',')) order.push_back(&t.columns_[cell]);
  for (std::size_t row = 2; std::getline(in, line); ++row) {
    if (in.eof()) break;  // a last line without its newline was cut off (a killed recorder)
    std::string_view rest(line);
    std::size_t i = 0;
    for (; i < order.size() && !rest.empty(); ++i) {
      const std::size_t comma = std::min(rest.find(','), rest.size());
      order[i]->push_back(number(rest.substr(0, comma), path, row, i + 1));
      rest.remove_prefix(std::min(comma + 1, rest.size()));
    }
    if (i != order.size()) throw std::runtime_error(path + ":" + std::to_string(row) + ": too few columns");
    ++t.rows_;
  }
  return t;
}

const std::vector<double>& CsvTable::column(const std::string& name) const {
  auto it = columns_.find(name);
  if (it == columns_.end()) throw std::runtime_error(path_ + ": no column '" + name + "'");
  return it->second;
}

}  // namespace heli
