// `rheo plugins`: every plugin found, for people (text) and programs (JSON).
#pragma once

#include "plugin_loader.hpp"

#include <string>

namespace rheo::host {

std::string plugins_text(const PluginRegistry& plugins);
std::string plugins_json(const PluginRegistry& plugins);  // one JSON document, pretty-printed

}  // namespace rheo::host
