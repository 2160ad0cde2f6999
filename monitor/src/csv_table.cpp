#include "heli/monitor/csv_table.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace heli {

namespace {

// One cell as a number; a cut or garbled one (a writer killed mid-row) names the file, row and column.
double number(const std::string& cell, const std::string& path, std::size_t row, std::size_t column) {
  char* end = nullptr;
  const double x = std::strtod(cell.c_str(), &end);
  if (cell.empty() || *end != '\0')
    throw std::runtime_error(path + ":" + std::to_string(row) + ": column " + std::to_string(column) + " is '" + cell +
                             "', not a number");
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
    std::istringstream cells(line);
    std::size_t i = 0;
    for (; i < order.size() && std::getline(cells, cell, ','); ++i) order[i]->push_back(number(cell, path, row, i + 1));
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
