// magctl-pipeline: from a recorded CSV to a running controller (docs/pipeline.md).
//
//   magctl-pipeline [--out DIR]               both simulated rigs: record → identify → JSON →
//                                             realise → design → closed loop; files in DIR (default .)
//   magctl-pipeline --model FILE.json [--fs HZ]   a model magctl-identify wrote: realise, design,
//                                             and run both controllers against the model itself
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>

#include "pipeline.hpp"

namespace {

int fail(const magctl::Error& e) {
  std::fprintf(stderr, "magctl-pipeline: %.*s\n", int(e.what().size()), e.what().data());
  return 1;
}

int usage() {
  std::fprintf(stderr, "usage: magctl-pipeline [--out DIR] | --model FILE.json [--fs HZ]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  namespace pl = magctl::pipeline;
  std::filesystem::path out = ".";
  std::string model_path;
  double fs = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (i + 1 >= argc) return usage();
    if (a == "--out") out = argv[++i];
    else if (a == "--model") model_path = argv[++i];
    else if (a == "--fs") {
      char* end = nullptr;
      fs = std::strtod(argv[++i], &end);
      if (end == argv[i] || *end != '\0' || !(fs > 0) || !std::isfinite(fs)) {
        std::fprintf(stderr, "magctl-pipeline: --fs %s: expected a sample rate in Hz > 0\n", argv[i]);
        return 2;
      }
    } else return usage();
  }

  if (!model_path.empty()) {
    auto m = magctl::io::load_model(model_path);
    if (!m) return fail(m.error());
    double T = m->sample_time.value_or(0);
    if (fs > 0) T = 1 / fs;
    if (!(T > 0)) {
      std::fprintf(stderr, "magctl-pipeline: %s has no sample_time: give --fs HZ\n", model_path.c_str());
      return 2;
    }
    auto truth = pl::rig_from_model(m->model, model_path);
    if (!truth) return fail(truth.error());
    auto rep = pl::control(*truth, m->model, T);
    if (!rep) return fail(rep.error());
    pl::print(*rep, *truth, stdout);
    return 0;
  }

  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) {
    std::fprintf(stderr, "magctl-pipeline: cannot create %s: %s\n", out.string().c_str(), ec.message().c_str());
    return 1;
  }
  for (const pl::Rig& rig : {pl::bj_rig(), pl::thesis_rig()}) {
    auto rep = pl::run(rig, out);
    if (!rep) return fail(rep.error());
    pl::print(*rep, rig, stdout);
  }
  return 0;
}
