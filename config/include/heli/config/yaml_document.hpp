// A YAML document as heli reads one (a config, a scenario, `heli tune --list`): yaml-cpp's tree,
// refused with a ConfigError naming the problem and its line when the text is not YAML, when an
// alias refers to a node that contains it (`&a [*a]`: a tree without end, which every walk of it
// (a message that shows a value, a copy, a merge) followed until the stack overflowed), or when
// aliases of aliases expand it beyond 100 000 nodes (a walk of exponential time).
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>

namespace heli {

YAML::Node load_yaml_document(const std::string& text);

}  // namespace heli
