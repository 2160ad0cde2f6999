// `heli qp FILE [--out SOLUTIONS]`: solves every QP of a heli_qp_v1 file.
#pragma once

#include <string>

namespace heli {

int run_qp_tool(const std::string& path, const std::string& out_path);

}  // namespace heli
