#include <wayfinder/sim/buildings.h>

#include <unistd.h>

#include <filesystem>
#include <vector>
#include <wayfinder/core/error.h>

namespace wayfinder::sim {

std::string findBuilding(const std::string& name) {
  namespace fs = std::filesystem;
  std::vector<fs::path> cands = {name, name + ".json",
                                 fs::path("data/buildings") / (name + ".json")};
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof(exe) - 1);
  if (n > 0) {
    exe[n] = 0;
    const fs::path d = fs::path(exe).parent_path();
    for (const fs::path& up : {d / "..", d / "../..", d})
      cands.push_back(up / "data/buildings" / (name + ".json"));
  }
  for (const auto& c : cands)
    if (fs::is_regular_file(c)) return c.string();
  throw InputError("building '" + name +
                   "' not found (give a plan file or one of: office, library, station, "
                   "corridor_repetitive)");
}

}  // namespace wayfinder::sim
