#pragma once
/// @file The bundled buildings (data/buildings/*.json): finding a plan file by name.

#include <string>

namespace wayfinder::sim {

/// The plan file for `name`: the name itself or name.json when such a file exists, else a
/// bundled building data/buildings/<name>.json, looked up from the working directory and
/// beside the running executable (build/ or its parents). Throws InputError naming the
/// bundled buildings when none is found.
std::string findBuilding(const std::string& name);

}  // namespace wayfinder::sim
