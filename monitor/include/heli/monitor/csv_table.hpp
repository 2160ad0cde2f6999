// A recorded topic read back: columns by header name. Throws std::runtime_error naming the file.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace heli {

class CsvTable {
 public:
  static CsvTable read(const std::string& path);
  const std::vector<double>& column(const std::string& name) const;
  bool has(const std::string& name) const { return columns_.count(name) > 0; }
  std::size_t rows() const { return rows_; }

 private:
  std::string path_;
  std::map<std::string, std::vector<double>> columns_;
  std::size_t rows_ = 0;
};

}  // namespace heli
