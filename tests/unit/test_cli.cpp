// Bad input through the real binary (EMDEN_BIN, set by `make unit`): exit status 2 and one
// line "emden: error: ..." naming the file, line and key; nothing already written is touched.
// Failed runs (time-step collapse, kernel wider than half a periodic box): exit status 1 and
// "emden: run failed: ..." with the documented message.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <nlohmann/json.hpp>

#include "test_files.hpp"
#include "util/params.hpp"
#include "util/suggest.hpp"

namespace fs = std::filesystem;

namespace {

using emden_test::emden_bin;
using emden_test::shell_status;
using emden_test::slurp;
using emden_test::TempDir;

struct Result {
  int status = -1;
  std::string err, out;
};


class CLI : public ::testing::Test {
 protected:
  void SetUp() override {
    // `make unit` builds bin/emden first; a missing binary is a failure, not a skip.
    if (!fs::exists(emden_bin())) FAIL() << "binary " << emden_bin() << " not built (run `make unit`)";
  }

  std::string write(const std::string& name, const std::string& text) { return tmp_.write(name, text); }

  Result run(const std::string& args) {
    const std::string errfile = dir_ + "/stderr.txt", outfile = dir_ + "/stdout.txt";
    Result r;
    r.status = shell_status(emden_bin() + " " + args + " >" + outfile + " 2>" + errfile);
    r.err = slurp(errfile);
    r.out = slurp(outfile);
    return r;
  }

  void expect_bad_input(const Result& r, const std::vector<std::string>& must_mention) {
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_EQ(r.err.rfind("emden: error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line expected: " << r.err;
    for (const auto& s : must_mention) EXPECT_NE(r.err.find(s), std::string::npos) << "missing '" << s << "' in: " << r.err;
  }

  std::string good_params() {
    return "[ic]\ngenerator = \"uniform\"\nparticles = 512\n\n[time]\nend = 0.0\n\n[output]\ndir = \"" + dir_ +
           "/out\"\n";
  }

  const TempDir tmp_{"emden_cli"};
  const std::string dir_ = tmp_.str();
};

}  // namespace

TEST_F(CLI, UnknownKeyNamesFileLineAndKey) {
  const std::string f = write("p.toml", "[ic]\ngenerator = \"uniform\"\n\n[eos]\ngama = 1.4\n");
  expect_bad_input(run("run " + f), {f + ":5", "eos.gama", "unknown"});
}

TEST_F(CLI, WrongTypeNamesFileLineAndKey) {
  const std::string f = write("p.toml", "[time]\nend = \"soon\"\n");
  expect_bad_input(run("run " + f), {f + ":2", "time.end", "number"});
}

TEST_F(CLI, TomlSyntaxErrorNamesLine) {
  const std::string f = write("p.toml", "[time]\nend = 0.2\ncourant = = 3\n");
  expect_bad_input(run("run " + f), {f + ":3"});
}

TEST_F(CLI, BadChoiceAndOutOfRange) {
  const std::string f = write("p.toml", "[sph]\nkernel = \"gaussian\"\n");
  expect_bad_input(run("run " + f), {f + ":2", "sph.kernel", "gaussian"});
  const std::string g = write("q.toml", "[eos]\ngamma = 0.5\n");
  expect_bad_input(run("run " + g), {g + ":2", "eos.gamma"});
  const std::string k = write("k.toml", "[ic]\nparticles = -4\n");
  expect_bad_input(run("run " + k), {k + ":2", "ic.particles"});
}

TEST_F(CLI, KeyOutsideSection) {
  const std::string f = write("p.toml", "generator = \"sod\"\n");
  expect_bad_input(run("run " + f), {f + ":1", "generator"});
}

TEST_F(CLI, SetOverridesAreChecked) {
  const std::string f = write("p.toml", good_params());
  expect_bad_input(run("run " + f + " --set eos.gama=1.4"), {"--set", "eos.gama"});
  expect_bad_input(run("run " + f + " --set time.end=abc"), {"--set", "time.end", "number"});
  expect_bad_input(run("run " + f + " --set gravity.enabled=1"), {"--set", "gravity.enabled", "boolean"});
  expect_bad_input(run("run " + f + " --set noequals"), {"--set"});
}

TEST_F(CLI, MissingFilesAndOptions) {
  expect_bad_input(run("run " + dir_ + "/nope.toml"), {dir_ + "/nope.toml"});
  expect_bad_input(run("frobnicate x.toml"), {"frobnicate"});
  const std::string f = write("p.toml", good_params());
  expect_bad_input(run("run " + f + " --bogus"), {"--bogus"});
  expect_bad_input(run("run " + f + " --restart " + dir_ + "/none.hdf5"), {dir_ + "/none.hdf5"});
  expect_bad_input(run("ic " + f), {"-o"});
  expect_bad_input(run("run"), {"parameter file"});
}

TEST_F(CLI, BadInitialConditionFiles) {
  const std::string junk = write("junk.hdf5", "this is not an HDF5 file\n");
  const std::string f = write("p.toml", "[ic]\ngenerator = \"file\"\nfile = \"" + junk + "\"\n");
  expect_bad_input(run("run " + f), {junk});
  const std::string g = write("q.toml", "[ic]\ngenerator = \"file\"\nfile = \"" + dir_ + "/missing.hdf5\"\n");
  expect_bad_input(run("run " + g), {dir_ + "/missing.hdf5"});
  const std::string h = write("r.toml", "[ic]\ngenerator = \"file\"\n");
  expect_bad_input(run("run " + h), {"ic.file"});
}

TEST_F(CLI, UnwritableOutputDir) {
  write("afile", "x");
  const std::string f = write("p.toml", good_params());
  expect_bad_input(run("run " + f + " --set output.dir=" + dir_ + "/afile/sub"), {"output.dir"});
}

TEST_F(CLI, BadInputLeavesExistingOutputUntouched) {
  fs::create_directories(dir_ + "/out");
  const std::string precious = "# time step dt\n0 0 0\n";
  write("out/energy.txt", precious);
  write("out/snapshot_0000.hdf5", "old snapshot bytes");
  const std::string f = write("p.toml", good_params() + "[viscosity]\nswitch = \"magic\"\n");
  expect_bad_input(run("run " + f), {"viscosity.switch"});
  EXPECT_EQ(slurp(dir_ + "/out/energy.txt"), precious);
  EXPECT_EQ(slurp(dir_ + "/out/snapshot_0000.hdf5"), "old snapshot bytes");
}

TEST_F(CLI, HelpVersionAndZeroLengthRun) {
  EXPECT_EQ(run("--help").status, 0);
  EXPECT_EQ(run("--version").status, 0);
  const std::string f = write("p.toml", good_params());
  const Result r = run("run " + f);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ + "/out/snapshot_0000.hdf5"));
  EXPECT_FALSE(fs::exists(dir_ + "/out/snapshot_0001.hdf5"));
  EXPECT_TRUE(fs::exists(dir_ + "/out/energy.txt"));
  EXPECT_TRUE(fs::exists(dir_ + "/out/summary.json"));
  // A --set string value that is not valid TOML is taken as a string.
  const Result r2 = run("run " + f + " --set output.dir=" + dir_ + "/out2");
  EXPECT_EQ(r2.status, 0) << r2.err;
  EXPECT_TRUE(fs::exists(dir_ + "/out2/snapshot_0000.hdf5"));
}

TEST_F(CLI, SignalWritesCheckpointAndExits128PlusN) {
  // SIGINT during the run loop must leave a restart file and exit 130.  The signal is sent
  // once the run has written its first energy row (the loop has started and signals are
  // deferred to the end of a step), not after a fixed delay: on a loaded machine a timed
  // signal arrived during the set-up, where there is nothing to save (CI failed so once).
  const std::string out = dir_ + "/sig";
  const std::string f = write("p.toml", "[ic]\ngenerator = \"uniform\"\nparticles = 4000\npressure = 1.0\n\n"
                                        "[time]\nend = 100.0\n\n[output]\nsnapshot_interval = 0.0\ndir = \"" +
                                            out + "\"\n");
  const std::string script = emden_bin() + " run " + f + " >/dev/null 2>" + dir_ + "/stderr.txt & pid=$!; i=0; " +
                             "while [ ! -s " + out + "/energy.txt ] && [ $i -lt 1200 ]; do sleep 0.1; i=$((i+1)); done; " +
                             "sleep 0.5; kill -INT $pid; wait $pid";
  const int status = shell_status(script);
  const std::string err = slurp(dir_ + "/stderr.txt");
  EXPECT_EQ(status, 130) << err;
  bool restart = false;
  for (const auto& e : fs::directory_iterator(out))
    restart = restart || e.path().filename().string().rfind("restart_", 0) == 0;
  EXPECT_TRUE(restart) << err;
  EXPECT_TRUE(fs::exists(out + "/summary.json")) << err;
}

TEST_F(CLI, TimeStepCollapseExits1WithMessage) {
  // Any step is below time.dt_min = 0.5: the first one aborts the run.
  const std::string f = write("p.toml", "[ic]\ngenerator = \"uniform\"\nparticles = 512\npressure = 1.0\n\n"
                                        "[time]\nend = 1.0\ndt_min = 0.5\n\n[output]\ndir = \"" + dir_ + "/out\"\n"
                                        "progress_interval = 1e9\n");
  const Result r = run("run " + f);
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_EQ(r.err.rfind("emden: run failed: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("time step collapse"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("time.dt_min"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("worst IDs"), std::string::npos) << r.err;
}

TEST_F(CLI, KernelWiderThanHalfThePeriodicBoxExits1WithMessage) {
  // 64 particles in the unit box: h = 1.2/4, support 2h = 0.6 > 0.5 (and N = 64 is above
  // the neighbour number 58.9, which fewer particles would be refused for, with exit 2).
  const std::string f = write("p.toml", "[ic]\ngenerator = \"uniform\"\nparticles = 64\nlattice = \"cubic\"\n\n"
                                        "[time]\nend = 0.1\n\n[output]\ndir = \"" + dir_ + "/out\"\n");
  const Result r = run("run " + f);
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_EQ(r.err.rfind("emden: run failed: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("half the periodic box"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("particle "), std::string::npos) << r.err;
}

TEST_F(CLI, AnEnergyErrorAboveOnePercentWarnsOnceAndIsRecorded) {
  // The Evrard collapse in two steps of 0.3 (time.courant = 10, the largest the range
  // check allows, and time.force_factor = 2): |dE/E| ~ 0.3.  The run ends
  // (exit 0), warns once on stderr naming the time, and summary.json says so; the same
  // problem with its own step factors does not warn.
  const std::string common = "run params/evrard.toml --set ic.particles=1000 --set time.end=0.6 "
                             "--set output.snapshot_interval=0.3 --set output.progress_interval=1e9 ";
  const Result bad = run(common + "--set time.courant=10 --set time.force_factor=2 --set output.dir='\"" + dir_ +
                         "/bad\"'");
  EXPECT_EQ(bad.status, 0) << bad.err;
  std::size_t count = 0;
  for (std::size_t at = bad.err.find("emden: warning: "); at != std::string::npos;
       at = bad.err.find("emden: warning: ", at + 1))
    ++count;
  EXPECT_EQ(count, 1u) << bad.err;
  EXPECT_NE(bad.err.find("exceeds 0.01"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("time.courant"), std::string::npos) << bad.err;
  const std::string s1 = slurp(dir_ + "/bad/summary.json");
  EXPECT_NE(s1.find("\"energy_warning\": true"), std::string::npos) << s1;
  const Result good = run(common + "--set output.dir='\"" + dir_ + "/good\"'");
  EXPECT_EQ(good.status, 0) << good.err;
  EXPECT_EQ(good.err.find("warning"), std::string::npos) << good.err;
  const std::string s2 = slurp(dir_ + "/good/summary.json");
  EXPECT_NE(s2.find("\"energy_warning\": false"), std::string::npos) << s2;
}

TEST_F(CLI, ARestartNeedsNoParameterFileAndNoSetAgain) {
  // A run started with --set ic.spacing (as a user sizes a problem) continues from its
  // restart file alone, and with its parameter file but without that --set: the ic.* keys
  // are the file's (said once on stderr), the physics is checked as before.
  const std::string out = dir_ + "/run";
  const std::string start = "run params/sod.toml --set ic.spacing=0.03125 --set time.end=0.02 "
                            "--set output.progress_interval=1e9 --set output.dir='\"" + out + "\"'";
  ASSERT_EQ(run(start).status, 0);
  const Result alone = run("run --restart " + out + "/restart_0000.hdf5 --set time.end=0.04");
  EXPECT_EQ(alone.status, 0) << alone.err;
  EXPECT_EQ(alone.err.find("error"), std::string::npos) << alone.err;
  const Result with_file = run("run params/sod.toml --restart " + out + "/restart_0001.hdf5 --set time.end=0.06");
  EXPECT_EQ(with_file.status, 0) << with_file.err;
  EXPECT_NE(with_file.err.find("ic.spacing = 0.03125"), std::string::npos) << with_file.err;
  const std::string s = slurp(out + "/summary.json");
  EXPECT_NE(s.find("\"time\": 0.06"), std::string::npos) << s;
  // Physics still may not change.
  const Result changed = run("run --restart " + out + "/restart_0002.hdf5 --set time.end=0.08 --set eos.gamma=1.6");
  EXPECT_EQ(changed.status, 2) << changed.err;
  EXPECT_NE(changed.err.find("eos.gamma"), std::string::npos) << changed.err;
  // 'run' with neither a parameter file nor --restart is still refused.
  const Result none = run("run");
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.err.find("needs a parameter file"), std::string::npos) << none.err;
}

TEST_F(CLI, AFolderOfAnotherRunIsRefusedBeforeAnyWork) {
  // The folder check comes before the initial conditions (and so before any relaxation): a
  // run whose initial-condition file does not exist is refused for the folder, the other
  // run's files untouched.
  const std::string out = dir_ + "/taken";
  ASSERT_EQ(run("run params/sod.toml --set ic.spacing=0.03125 --set time.end=0.01 --set output.progress_interval=1e9 "
                "--set output.dir='\"" + out + "\"'")
                .status,
            0);
  const std::string before = slurp(out + "/energy.txt");
  const Result r = run("run params/polytrope_equilibrium.toml --set ic.generator='\"file\"' "
                       "--set ic.file='\"" + dir_ + "/no_such_file.hdf5\"' --set output.dir='\"" + out + "\"'");
  expect_bad_input(r, {"output.dir", "another run's files"});
  const std::string after = slurp(out + "/energy.txt");
  EXPECT_EQ(before, after);
}

TEST_F(CLI, AWholeNumberWrittenAsAFloatIsAnInteger) {
  // "particles = 1e3" is 1000 (TOML users write 1e6); 2.5 is not a whole number.
  const std::string f = write("p.toml", "[ic]\ngenerator = \"uniform\"\nparticles = 1e3\n\n[time]\nend = 0.0\n\n"
                                        "[output]\ndir = \"" + dir_ + "/out\"\n");
  EXPECT_EQ(run("run " + f).status, 0);
  const emden::Params p = emden::Params::load(f);
  EXPECT_EQ(p.get_int("ic.particles"), 1000);
  const std::string g = write("q.toml", "[ic]\nparticles = 2.5\n");
  expect_bad_input(run("run " + g), {g + ":2", "ic.particles", "integer"});
  expect_bad_input(run("run " + f + " --set ic.particles=1000.5"), {"--set", "ic.particles"});
}

TEST_F(CLI, UnknownOptionsAndStrayArgumentsAreRefused) {
  // Exit 2 before any work: nothing is written into output.dir.
  const std::string f = write("p.toml", good_params());
  expect_bad_input(run("run " + f + " --bogus"), {"unknown option '--bogus'", "emden run --help"});
  expect_bad_input(run("run " + f + " -o " + dir_ + "/foo.hdf5"), {"unknown option '-o'", "emden ic"});
  expect_bad_input(run("run " + f + " extra"), {"unexpected argument 'extra'"});
  expect_bad_input(run("run " + f + " --restart"), {"--restart", "needs a value"});
  expect_bad_input(run("run --restart a.hdf5 --restart b.hdf5"), {"--restart", "more than once"});
  expect_bad_input(run("ic " + f + " -o " + dir_ + "/ic.hdf5 --restart x.hdf5"), {"unknown option '--restart'"});
  expect_bad_input(run("ic " + f + " -o " + dir_ + "/ic.hdf5 " + f), {"unexpected argument '" + f + "'"});
  expect_bad_input(run("--list-params " + f), {"--list-params", f});
  expect_bad_input(run("--version run " + f), {"--version", "run"});
  expect_bad_input(run("--bogus"), {"unknown option '--bogus'", "emden --help"});
  EXPECT_FALSE(fs::exists(dir_ + "/out"));
  EXPECT_FALSE(fs::exists(dir_ + "/foo.hdf5"));
  EXPECT_FALSE(fs::exists(dir_ + "/ic.hdf5"));
}

TEST_F(CLI, AMisspeltOptionOrCommandNamesTheNearestOne) {
  const std::string f = write("p.toml", good_params());
  expect_bad_input(run("run " + f + " --restrat " + dir_ + "/r.hdf5"), {"'--restrat'", "did you mean '--restart'?"});
  expect_bad_input(run("run " + f + " --restrat=" + dir_ + "/r.hdf5"), {"did you mean '--restart'?"});
  expect_bad_input(run("run " + f + " --ovewrite"), {"'--ovewrite'", "did you mean '--overwrite'?"});
  expect_bad_input(run("ic " + f + " --sett ic.seed=3 -o " + dir_ + "/ic.hdf5"), {"did you mean '--set'?"});
  expect_bad_input(run("rn " + f), {"unknown command 'rn'", "did you mean 'run'?"});
  // Nothing near: no guess ("-o" is not a misspelt "-h").
  for (const auto& args : {"run " + f + " -o x.hdf5", "run " + f + " --frobnicate", "frobnicate " + f}) {
    const Result r = run(args);
    expect_bad_input(r, {});
    EXPECT_EQ(r.err.find("did you mean"), std::string::npos) << r.err;
  }
}

TEST_F(CLI, AMisspeltParameterKeyNamesTheNearestKey) {
  // In a file (its line, as before) and in --set alike.
  const std::string f = write("p.toml", "[ic]\ngenerator = \"uniform\"\n\n[time]\nends = 0.5\n");
  expect_bad_input(run("run " + f), {f + ":5", "unknown key 'time.ends'", "did you mean 'time.end'?"});
  const std::string g = write("q.toml", "[eos]\ngama = 1.4\n");
  expect_bad_input(run("run " + g), {g + ":2", "'eos.gama'", "did you mean 'eos.gamma'?"});
  const std::string ok = write("ok.toml", good_params());
  expect_bad_input(run("run " + ok + " --set time.ends=1"), {"--set time.ends=1", "did you mean 'time.end'?"});
  expect_bad_input(run("run " + ok + " --set eos.gama=1.4"), {"--set", "did you mean 'eos.gamma'?"});
  // The right name in the wrong section.
  expect_bad_input(run("run " + ok + " --set time.gamma=1.4"), {"did you mean 'eos.gamma'?"});
  // Nothing near: no guess.
  const Result r = run("run " + ok + " --set eos.zzzzzzzz=1");
  expect_bad_input(r, {"unknown key 'eos.zzzzzzzz'"});
  EXPECT_EQ(r.err.find("did you mean"), std::string::npos) << r.err;
  // The same through the library.
  try {
    emden::Params::load(g);
    ADD_FAILURE() << "eos.gama accepted";
  } catch (const emden::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("did you mean 'eos.gamma'?"), std::string::npos) << e.what();
  }
}

TEST(Suggest, EditDistanceAndNearestName) {
  EXPECT_EQ(emden::edit_distance("restrat", "restart"), 1u);  // (a swap is one edit)
  EXPECT_EQ(emden::edit_distance("time.ends", "time.end"), 1u);
  EXPECT_EQ(emden::edit_distance("", "abc"), 3u);
  EXPECT_EQ(emden::edit_distance("kitten", "sitting"), 3u);
  const std::vector<std::string> names = {"set", "restart", "overwrite", "h", "help"};
  EXPECT_EQ(emden::nearest_name("restrat", names), "restart");
  EXPECT_EQ(emden::nearest_name("o", names), "");  // (one character: no room for an edit)
  EXPECT_EQ(emden::nearest_name("frobnicate", names), "");
  EXPECT_EQ(emden::did_you_mean("sett", names), " (did you mean 'set'?)");
  EXPECT_EQ(emden::did_you_mean("xyz", names), "");
}

TEST_F(CLI, HelpOfEachCommandNamesItsOptions) {
  const Result top = run("--help");
  EXPECT_EQ(top.status, 0) << top.err;
  EXPECT_EQ(top.err, "");
  for (const char* s : {"emden run PARAMS.toml", "emden ic PARAMS.toml -o FILE.hdf5", "--list-params", "--version",
                        "Exit status"})
    EXPECT_NE(top.out.find(s), std::string::npos) << s << " not in:\n" << top.out;
  const Result r = run("run --help");
  EXPECT_EQ(r.status, 0) << r.err;
  for (const char* s : {"usage: emden run", "--set KEY=VALUE", "--restart FILE", "--overwrite", "summary.json"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << " not in:\n" << r.out;
  EXPECT_EQ(r.out.find("-o,--output"), std::string::npos) << r.out;
  const Result i = run("ic -h");
  EXPECT_EQ(i.status, 0) << i.err;
  for (const char* s : {"usage: emden ic", "-o,--output FILE.hdf5", "--set KEY=VALUE"})
    EXPECT_NE(i.out.find(s), std::string::npos) << s << " not in:\n" << i.out;
  EXPECT_EQ(i.out.find("--restart"), std::string::npos) << i.out;
  // --list-params: the manual's parameter reference, one row per key.
  const Result l = run("--list-params");
  EXPECT_EQ(l.status, 0) << l.err;
  EXPECT_EQ(l.out.rfind("| key | type | default | unit | meaning |\n", 0), 0u) << l.out;
  EXPECT_EQ(static_cast<std::size_t>(std::count(l.out.begin(), l.out.end(), '\n')), emden::param_schema().size() + 2);
}

TEST_F(CLI, SetAndOverwriteApplyInCommandLineOrder) {
  // Of two that set one key the later wins (--overwrite is --set output.overwrite=true).
  const std::string f = write("p.toml", good_params());
  ASSERT_EQ(run("run " + f).status, 0);
  expect_bad_input(run("run " + f + " --overwrite --set output.overwrite=false"), {"output.dir"});
  const Result r = run("run " + f + " --set output.overwrite=false --overwrite --set=time.end=0.0");
  EXPECT_EQ(r.status, 0) << r.err;
}

TEST_F(CLI, SummaryJsonParsesWithItsKeysInOrder) {
  const std::string f = write("p.toml", good_params());
  const Result r = run("run " + f);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string text = slurp(dir_ + "/out/summary.json");
  nlohmann::ordered_json j;
  ASSERT_NO_THROW(j = nlohmann::ordered_json::parse(text)) << text;
  ASSERT_TRUE(j.is_object()) << text;
  const std::vector<std::string> keys = {
      "steps", "time", "particles", "wall_s", "wall_s_this_run", "runs", "particle_updates", "updates_per_second",
      "threads", "ranks",
      "exchange_bytes_received", "file_writers", "peak_rss_bytes_per_rank", "rss_bytes_at_end_per_rank",
      "rebalances", "halo_bytes_sent", "tree_bytes_sent", "gravity_bytes_sent", "migration_bytes_sent",
      "gathered_bytes_sent", "h_iterations_per_particle", "h_bisections", "mean_neighbours", "individual_steps",
      "energy_rel_error_final", "energy_rel_error_max", "energy_warning", "energy_warning_threshold", "run_id",
      "phases"};
  std::vector<std::string> got;
  for (const auto& [k, v] : j.items()) got.push_back(k);
  EXPECT_EQ(got, keys) << text;
  EXPECT_TRUE(j["steps"].is_number_integer()) << text;
  EXPECT_EQ(j["steps"], 0) << text;
  EXPECT_TRUE(j["particles"].is_number_integer() && j["particles"] > 0) << text;  // (about ic.particles = 512)
  EXPECT_EQ(j["time"], 0) << text;
  EXPECT_TRUE(j["wall_s"].is_number()) << text;
  EXPECT_TRUE(j["individual_steps"].is_boolean()) << text;
  EXPECT_EQ(j["energy_warning"], false) << text;
  EXPECT_EQ(j["energy_warning_threshold"], 0.01) << text;
  EXPECT_TRUE(j["run_id"].is_string()) << text;
  ASSERT_TRUE(j["phases"].is_object()) << text;
  for (const auto& [k, v] : j["phases"].items()) EXPECT_TRUE(v.is_number()) << k << " in " << text;
  // The layout scripts grep for: two-space indents, "key": value, one key a line.
  EXPECT_NE(text.find("\n  \"energy_warning\": false,\n"), std::string::npos) << text;
  EXPECT_EQ(text.back(), '\n');
  EXPECT_FALSE(fs::exists(dir_ + "/out/summary.json.tmp"));
}
