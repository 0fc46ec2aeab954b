// emden command line: run a simulation, write initial conditions, list parameters.
#include <malloc.h>
#include <omp.h>

#include <unistd.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "ics/initial_conditions.hpp"
#include "integrate/simulation.hpp"
#include "io/hdf5_util.hpp"
#include "io/restart.hpp"
#include "parallel/comm.hpp"
#include "util/build_info.hpp"
#include "util/params.hpp"
#include "util/signals.hpp"
#include "util/suggest.hpp"


namespace {

struct Cli {
  std::string command;  // "run" or "ic"; empty for --version and --list-params
  std::string params_file, output, restart;
  std::vector<std::string> overrides;  // "key=value", in command-line order (--overwrite's too)
  bool version = false, list_params = false;
};

// Help was asked for and has been printed: exit 0.
struct HelpPrinted {};

const char* kUsage =
    "usage:\n"
    "  emden run PARAMS.toml [--set KEY=VALUE]... [--restart FILE] [--overwrite]\n"
    "  emden run --restart FILE [--set KEY=VALUE]...   (the run's parameters from FILE)\n"
    "  emden ic PARAMS.toml -o FILE.hdf5 [--set KEY=VALUE]...\n"
    "  emden --list-params | --help | --version\n";
const char* kRunUsage =
    "usage: emden run PARAMS.toml [--set KEY=VALUE]... [--restart FILE] [--overwrite]\n"
    "       emden run --restart FILE [--set KEY=VALUE]...\n";
const char* kIcUsage = "usage: emden ic PARAMS.toml -o FILE.hdf5 [--set KEY=VALUE]...\n";
const char* kRunAbout =
    "Runs the problem PARAMS.toml describes, writing snapshots, energy.txt, summary.json and\n"
    "restart files into output.dir.\n";
const char* kIcAbout =
    "Writes the initial conditions PARAMS.toml describes (after any relaxation stage), with\n"
    "their densities and forces, to FILE.hdf5 in the snapshot layout; the file can be read back\n"
    "with ic.generator = \"file\".\n";
const char* kSetHelp =
    "--set section.key=value overrides one parameter (value in TOML syntax; anything that is\n"
    "not valid TOML is taken as a string), e.g. --set time.end=0.5 --set output.dir=runs/x";

// CLI11's help with emden's usage lines (CLI11's own would be "emden run [OPTIONS] [PARAMS.toml]"),
// a command's long description after them (its short one is for the list of commands).
class HelpFormatter : public CLI::Formatter {
 public:
  std::string make_description(const CLI::App* app) const override {
    return app->get_parent() ? std::string() : CLI::Formatter::make_description(app);
  }
  std::string make_usage(const CLI::App* app, std::string) const override {
    const std::string& n = app->get_name();
    if (n == "run") return std::string(kRunUsage) + "\n" + kRunAbout;
    if (n == "ic") return std::string(kIcUsage) + "\n" + kIcAbout;
    return kUsage;
  }
};

// The long and short names of app's options with their dashes ("--restart", "-o").
std::vector<std::string> option_names(const CLI::App& app) {
  std::vector<std::string> names;
  for (const CLI::Option* o : app.get_options()) {
    for (const auto& n : o->get_lnames()) names.push_back("--" + n);
    for (const auto& n : o->get_snames()) names.push_back("-" + n);
  }
  return names;
}

std::string without_dashes(const std::string& s) { return s.substr(std::min(s.find_first_not_of('-'), s.size())); }

// What to say after "unknown option 'OPT'": the nearest of app's options, else the command
// that does take it, else where the help is.
std::string unknown_option_hint(const std::string& arg, const CLI::App& app) {
  const std::string opt = arg.substr(0, arg.find('='));  // (--restrat=FILE)
  const std::vector<std::string> own = option_names(app);
  std::vector<std::string> bare;  // (compared without dashes: "-o" is not a misspelt "-h")
  for (const auto& n : own) bare.push_back(without_dashes(n));
  const std::string near = emden::nearest_name(without_dashes(opt), bare);
  for (std::size_t i = 0; i < own.size() && !near.empty(); ++i)
    if (bare[i] == near) return " (did you mean '" + own[i] + "'?)";
  const CLI::App* top = app.get_parent() ? app.get_parent() : &app;
  for (const CLI::App* cmd : top->get_subcommands({}))
    if (cmd != &app)
      for (const auto& n : option_names(*cmd))
        if (n == opt) return " (an option of 'emden " + cmd->get_name() + "')";
  return std::string(" (try ") + (app.get_parent() ? "emden " + app.get_name() : "emden") + " --help)";
}

// Arguments CLI11 left over (it is told to allow them) are refused, an option first.
void refuse_leftovers(const CLI::App& app) {
  const std::vector<std::string> left = app.remaining();
  for (const auto& a : left)
    if (a.size() > 1 && a[0] == '-') throw emden::InputError("unknown option '" + a + "'" + unknown_option_hint(a, app));
  if (left.empty()) return;
  if (!app.get_parent()) {
    std::vector<std::string> commands;
    for (const CLI::App* cmd : app.get_subcommands({})) commands.push_back(cmd->get_name());
    const std::string near = emden::did_you_mean(left[0], commands);
    throw emden::InputError("unknown command '" + left[0] + "'" + (near.empty() ? " (try emden --help)" : near));
  }
  throw emden::InputError("unexpected argument '" + left[0] + "'");
}

Cli parse_cli(int argc, char** argv) {
  Cli c;
  if (argc < 2) throw emden::InputError("no command given (try emden --help)");
  CLI::App app("Smoothed-particle hydrodynamics with self-gravity.", "emden");
  app.formatter(std::make_shared<HelpFormatter>());
  app.footer(std::string(kSetHelp) +
             "\nExit status: 0 done, 1 run failed, 2 bad input, 128+N after signal N (checkpoint written).");
  app.allow_extras();  // (refuse_leftovers)
  app.require_subcommand(0, 1);
  app.set_help_flag("-h,--help", "this help (emden run --help, emden ic --help: one command's)");
  app.add_flag("--version", c.version, "the version and the build options");
  app.add_flag("--list-params", c.list_params,
               "every parameter with its type, default, unit and meaning (a markdown table)");

  // --set and --overwrite are kept in command-line order: of two that set a key, the later wins.
  auto add_set = [&c](CLI::App* cmd) {
    cmd->add_option_function<std::string>(
           "--set", [&c](const std::string& kv) { c.overrides.push_back(kv); },
           "override one parameter (TOML value), e.g. --set time.end=0.5; repeatable")
        ->type_name("KEY=VALUE")
        ->trigger_on_parse();
  };

  CLI::App* run = app.add_subcommand("run", "run a simulation, or continue one from a restart file");
  run->footer(std::string(kSetHelp) + "\nExit status: 0 done, 1 run failed, 2 bad input, 128+N after signal N.");
  run->allow_extras();
  run->set_help_flag("-h,--help", "this help");
  run->add_option("PARAMS.toml", c.params_file, "the parameter file (not needed with --restart)")->type_name("");
  add_set(run);
  run->add_option("--restart", c.restart,
                  "continue from a restart file, with its parameters when no PARAMS.toml\n"
                  "is given; writes into FILE's folder unless --set output.dir is given;\n"
                  "the physics parameters must match the file's (the ic.* keys are the\n"
                  "file's); e.g. --set time.end=2 to run on")
      ->type_name("FILE");
  run->add_flag_callback(
         "--overwrite", [&c] { c.overrides.push_back("output.overwrite=true"); },
         "replace another run's files in output.dir (= --set output.overwrite=true)")
      ->trigger_on_parse();

  CLI::App* ic = app.add_subcommand("ic", "write only the initial conditions a parameter file describes");
  ic->footer(std::string(kSetHelp) + "\nExit status: 0 done, 1 failed, 2 bad input.");
  ic->allow_extras();
  ic->set_help_flag("-h,--help", "this help");
  ic->add_option("PARAMS.toml", c.params_file, "the parameter file")->type_name("");
  ic->add_option("-o,--output", c.output, "the file to write")->type_name("FILE.hdf5");
  add_set(ic);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    // (the help of the command it was given to)
    std::fputs(app.help().c_str(), stdout);
    throw HelpPrinted{};
  } catch (const CLI::ParseError& e) {
    // One line, in emden's words for an option without its value or given twice.
    std::string what = e.what();
    const std::string name = what.substr(0, what.find(':'));
    if (what.find(": 1 required") != std::string::npos) what = "option " + name + " needs a value";
    else if (what.find(": At Most 1 required") != std::string::npos) what = "option " + name + " is given more than once";
    else std::replace(what.begin(), what.end(), '\n', ' ');
    throw emden::InputError(what);
  }
  for (const CLI::App* cmd : {run, ic})
    if (cmd->parsed()) c.command = cmd->get_name();
  if (c.version || c.list_params) {
    // (`--list-params FILE` would print the same table whatever FILE says)
    const std::string flag = c.version ? "--version" : "--list-params";
    std::vector<std::string> rest = app.remaining();
    if (!c.command.empty()) rest.insert(rest.begin(), c.command);
    if (c.version && c.list_params) rest.insert(rest.begin(), "--list-params");
    if (!rest.empty()) throw emden::InputError(flag + " takes no other argument (got '" + rest[0] + "')");
    return c;
  }
  refuse_leftovers(app);
  for (const CLI::App* cmd : {run, ic})
    if (cmd->parsed()) refuse_leftovers(*cmd);
  if (c.command.empty()) throw emden::InputError("no command given (try emden --help)");
  // (`run --restart FILE` alone: the file holds the run's parameters)
  if (c.params_file.empty() && !(c.command == "run" && !c.restart.empty()))
    throw emden::InputError("'" + c.command + "' needs a parameter file (or, to continue a run, --restart FILE)");
  if (c.command == "ic" && c.output.empty()) throw emden::InputError("'ic' needs -o FILE.hdf5");
  return c;
}

// Every allocation of 1 MiB or more (particle arrays, force records, sort buffers) gets its
// own mapping, returned to the system when freed.  glibc's default raises this threshold to
// the size of each large block freed (up to 32 MiB), after which such arrays come from the
// heap, whose freed holes stay resident: at N = 10^6 that kept the peak RSS ~45 MB (43 B per
// particle) above the peak of live memory.  The price is page faults whenever a temporary
// array is allocated again (each tree rebuild): at N = 10^5 that made the Evrard run ~10%
// slower while saving nothing that matters beside the process's fixed ~30 MB.  So it is set
// first thing (the initial conditions and the first forces are where the holes form), and
// runs of fewer than 2^18 particles go back to heap arrays (a fixed 32 MiB threshold, the
// default's ceiling) once their size is known.
void tune_allocator_early() {
#ifdef M_MMAP_THRESHOLD
  mallopt(M_MMAP_THRESHOLD, 1 << 20);
#endif
}
void tune_allocator(std::size_t particles) {
#ifdef M_MMAP_THRESHOLD
  if (particles < (std::size_t(1) << 18)) {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 64 << 20);  // (what the default's dynamic threshold would set)
  }
#else
  (void)particles;
#endif
}

void list_params() {
  std::printf("| key | type | default | unit | meaning |\n| --- | --- | --- | --- | --- |\n");
  for (const auto& s : emden::param_schema()) {
    const char* t = s.type == emden::ParamType::Bool ? "bool"
                  : s.type == emden::ParamType::Int ? "integer"
                  : s.type == emden::ParamType::Float ? "float" : "string";
    std::printf("| `%s` | %s | `%s` | %s | %s |\n", s.key.c_str(), t, s.default_value.c_str(),
                s.unit.empty() ? "" : s.unit.c_str(), s.doc.c_str());
  }
}

}  // namespace

namespace {
int run_main(int argc, char** argv);
}

int main(int argc, char** argv) {
  // Before any other HDF5 call: files are then written straight to disk (see create_file).
  emden::h5::init_library();
  tune_allocator_early();
  // With MPI every rank runs the same program on the same input; rank 0 alone writes
  // files and prints (the other ranks' output would repeat its lines).
  emden::Comm::init(&argc, &argv);
  const emden::Comm comm = emden::Comm::world();
  if (!comm.root() && !std::getenv("EMDEN_ALL_RANKS_PRINT")) {  // (set: every rank prints, for debugging)
    if (!std::freopen("/dev/null", "w", stdout) || !std::freopen("/dev/null", "w", stderr)) emden::Comm::abort_all(1);
  }
  const int status = run_main(argc, argv);
  emden::Comm::finalize();
  return status;
}

namespace {
int run_main(int argc, char** argv) {
  try {
    const Cli cli = parse_cli(argc, argv);
    if (cli.version) {
      std::printf("emden %s (git %s)\ncompiler: %s\nbuild flags: %s, OpenMP %d, max threads %d, MPI %s\n",
                  emden::build_version(), emden::build_git_revision(), emden::build_compiler(),
                  emden::build_flags(), _OPENMP, omp_get_max_threads(),
                  emden::Comm::built_with_mpi() ? "yes" : "no");
      return 0;
    }
    if (cli.list_params) {
      list_params();
      return 0;
    }
    // Until the run loop starts, SIGINT/SIGTERM/SIGHUP stop at once (nothing to save yet).
    emden::install_signal_handlers();
    emden::Params params = cli.params_file.empty()
                               ? emden::Params::from_literals(cli.restart,
                                                              emden::read_restart_parameters(cli.restart),
                                                              cli.overrides)
                               : emden::Params::load(cli.params_file, cli.overrides);
    if (cli.command == "run" && !cli.restart.empty() && !cli.params_file.empty()) {
      // The initial-condition keys say how the run began: a restart keeps the file's over the
      // parameter file's (a run started with --set ic.particles=... needs no --set again).
      std::map<std::string, std::string> now;
      for (const auto& [k, v] : params.resolved()) now[k] = v;
      std::string kept;
      for (const auto& [key, literal] : emden::read_restart_parameters(cli.restart)) {
        // (an explicit --set of a different ic.* value cannot be honoured: the check refuses it)
        if (key.rfind("ic.", 0) != 0 || !emden::find_param_spec(key) || params.origin(key) == "--set") continue;
        const auto it = now.find(key);
        if (it == now.end() || it->second == literal) continue;
        kept += (kept.empty() ? "" : ", ") + key + " = " + literal + " (not " + it->second + ")";
        params.set_literal(key, literal, cli.restart);
      }
      if (!kept.empty() && emden::Comm::world().rank() == 0)
        std::fprintf(stderr, "emden: restart: the initial conditions' keys are the file's: %s\n", kept.c_str());
    }

    if (cli.command == "ic") {
      // Refuse an output that cannot be written before generating anything.
      namespace fs = std::filesystem;
      const fs::path out(cli.output);
      const fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
      std::error_code ec;
      if (fs::is_directory(out, ec)) throw emden::InputError("-o " + cli.output + ": is a folder");
      if (!fs::is_directory(parent, ec) || ::access(parent.c_str(), W_OK) != 0)
        throw emden::InputError("-o " + cli.output + ": cannot write into folder '" + parent.string() + "'");
      emden::Simulation sim(params);
      sim.start(emden::make_initial_conditions(params));
      try {
        // An initial-condition file for emden, SWIFT and GADGET-4: open boundaries are
        // shifted into a box for SWIFT, and no XDMF file is written beside it.
        emden::SnapshotMeta meta = sim.snapshot_meta();
        meta.initial_conditions = true;
        const emden::Particles all = sim.domain().gather_all();  // (MPI: each rank holds its piece)
        emden::write_snapshot(cli.output, all, meta, emden::file_writers(emden::Comm::world(), all.size()));
      } catch (const emden::InputError&) {
        throw;
      } catch (const std::exception& e) {
        throw emden::InputError(std::string("-o: ") + e.what());
      }
      std::fprintf(stderr, "emden: wrote %zu particles to %s\n", sim.domain().global_count(), cli.output.c_str());
      return 0;
    }
    emden::Simulation sim(params);
    if (!cli.restart.empty()) {
      sim.restart(cli.restart);
    } else {
      sim.check_output_folder_is_free();  // (before the initial conditions and any relaxation)
      sim.start(emden::make_initial_conditions(params));
    }
    tune_allocator(sim.particles().size());
    return sim.run();
  } catch (const HelpPrinted&) {
    return 0;
  } catch (const emden::InputError& e) {
    std::fprintf(stderr, "emden: error: %s\n", e.what());
    return 2;
  } catch (const emden::RunFailure& e) {
    std::fprintf(stderr, "emden: run failed: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    // Bad input and failed runs are met by every rank alike (the same input, replicated
    // state, files through on_root); anything else (out of memory, say) may be one rank's
    // alone, and the others would wait for it for ever.
    emden::ignore_signals_while_stopping();  // (another rank's abort may signal this one)
    std::fprintf(stderr, "emden: error: %s\n", e.what());
    if (emden::Comm::world().size() > 1) emden::Comm::abort_all(1);
    return 1;
  } catch (...) {
    emden::ignore_signals_while_stopping();
    std::fprintf(stderr, "emden: error: unknown exception\n");
    if (emden::Comm::world().size() > 1) emden::Comm::abort_all(1);
    return 1;
  }
}
}  // namespace
