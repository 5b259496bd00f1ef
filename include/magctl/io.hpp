#pragma once
/// \file io.hpp
/// Offline data and model I/O (opt-in, allocates; target magctl::io, needs nlohmann_json):
/// the streaming CSV reader and identified models as JSON. magctl.hpp does not include it.
#include "magctl/io/csv.hpp"
#include "magctl/io/model_json.hpp"
