// bench_emden SUBCOMMAND [ARGS...]: micro-benchmarks of the solver components.
// Other subcommands (density, hydro forces, I/O, ...) are added to the table below.
#include <cstdio>
#include <cstring>

#include "bench.hpp"

namespace {

struct Command {
  const char* name;
  int (*run)(int, char**);
  const char* help;
};

const Command kCommands[] = {
    {"hydro", bench_hydro, "SPH density + forces cost per particle vs N and threads [N...] (default 1e4 1e5 1e6)"},
    {"gravity", bench_gravity, "tree build and gravity time vs N [N...] (default 1e4 1e5 1e6)"},
    {"gravity-step", bench_gravity_step, "one tree build + gravity call on a concentrated set [--plummer N | --file F] [--reps R]"},
    {"gravity-accuracy", bench_gravity_accuracy, "tree force errors against direct summation (markdown table)"},
};

void usage() {
  std::fprintf(stderr, "usage: bench_emden SUBCOMMAND [ARGS...]\n");
  for (const Command& c : kCommands) std::fprintf(stderr, "  %-18s %s\n", c.name, c.help);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage();
    return 2;
  }
  for (const Command& c : kCommands)
    if (std::strcmp(argv[1], c.name) == 0) return c.run(argc - 1, argv + 1);
  std::fprintf(stderr, "bench_emden: unknown subcommand '%s'\n", argv[1]);
  usage();
  return 2;
}
