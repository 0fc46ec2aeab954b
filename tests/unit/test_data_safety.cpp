// Data safety through the real binary (EMDEN_BIN): restart files that always restart,
// output folders that never mix two runs, bad input refused before anything is written,
// write failures that fail the run cleanly, and signals before the first step.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <hdf5.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "io/run_folder.hpp"
#include "io/snapshot.hpp"
#include "io/ic_reader.hpp"
#include "util/errors.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;

namespace {

using emden_test::emden_bin;
using emden_test::slurp;


// Every file of a folder with its contents, to show that nothing was touched.
std::map<std::string, std::string> folder_contents(const std::string& dir) {
  std::map<std::string, std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) out[e.path().filename().string()] = slurp(e.path().string());
  return out;
}

struct Result {
  int status = -1;
  std::string err;
};

class DataSafety : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(emden_bin())) << "binary " << emden_bin() << " not built (make unit builds it)";
  }

  std::string path(const std::string& name) const { return tmp_.file(name); }
  std::string write(const std::string& name, const std::string& text) { return tmp_.write(name, text); }

  Result run(const std::string& args, const std::string& prefix = "") {
    const std::string errfile = path("stderr.txt");
    Result r;
    r.status = emden_test::shell_status(prefix + emden_bin() + " " + args + " >/dev/null 2>" + errfile);
    r.err = slurp(errfile);
    return r;
  }

  // Exit 2 and one line "emden: error: ..." mentioning every string.
  void expect_refused(const Result& r, const std::vector<std::string>& mention, int status = 2) {
    EXPECT_EQ(r.status, status) << r.err;
    EXPECT_EQ(r.err.rfind(status == 2 ? "emden: error: " : "emden: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line expected: " << r.err;
    for (const auto& s : mention) EXPECT_NE(r.err.find(s), std::string::npos) << "missing '" << s << "' in: " << r.err;
  }

  // A small self-gravitating Evrard sphere (a few seconds on 2 cores).
  std::string evrard(int n = 1000) {
    return write("evrard.toml", "[ic]\ngenerator = \"evrard\"\nparticles = " + std::to_string(n) +
                                    "\n\n[eos]\ngamma = 1.6666666666666667\n\n[gravity]\nenabled = true\n\n"
                                    "[conductivity]\nsignal = \"velocity\"\n\n[time]\nend = 0.5\n\n"
                                    "[output]\ndir = \"" + path("default_out") +
                                    "\"\nsnapshot_interval = 0.1\ncheckpoint_interval = 0.1\n");
  }

  // The Evrard sphere (c.params) run to t = 0.1 in a/ (its files then: c.before), continued
  // from restart_0000 to t_end under a file-size limit of `blocks` (ulimit -f, SIGXFSZ
  // ignored): c.run.
  struct Continued {
    std::string params;
    std::map<std::string, std::string> before;
    Result run;
  };
  void continue_under_file_limit(const std::string& t_end, int blocks, Continued& c) {
    c.params = evrard();
    ASSERT_EQ(run("run " + c.params + " --set time.end=0.1 --set output.dir=" + path("a")).status, 0);
    c.before = folder_contents(path("a"));
    c.run = run("run " + c.params + " --set time.end=" + t_end + " --restart " + path("a/restart_0000.hdf5"),
                "ulimit -f " + std::to_string(blocks) + "; trap '' XFSZ; ");
  }

  const emden_test::TempDir tmp_{"emden_safety"};
  const std::string dir_ = tmp_.str();
};

// Both runs' last snapshot and every energy row are the same bits.
void expect_same_run(const std::string& a, const std::string& b, const std::string& last_snapshot) {
  EXPECT_EQ(slurp(a + "/energy.txt"), slurp(b + "/energy.txt"));
  emden::InitialConditions x = emden::read_initial_conditions(a + "/" + last_snapshot);
  emden::InitialConditions y = emden::read_initial_conditions(b + "/" + last_snapshot);
  ASSERT_EQ(x.particles.size(), y.particles.size());
  EXPECT_EQ(x.time, y.time);
  for (std::size_t i = 0; i < x.particles.size(); ++i) {
    ASSERT_EQ(x.particles.id[i], y.particles.id[i]);
    ASSERT_EQ(x.particles.pos[i].x, y.particles.pos[i].x) << i;
    ASSERT_EQ(x.particles.pos[i].z, y.particles.pos[i].z) << i;
    ASSERT_EQ(x.particles.vel[i].y, y.particles.vel[i].y) << i;
    ASSERT_EQ(x.particles.u[i], y.particles.u[i]) << i;
  }
}

// Modify one PartType0 dataset (row `row`, component `comp`) of an HDF5 file in place.
void poke_dataset(const std::string& file, const std::string& name, std::size_t row, int comp, double value) {
  hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  ASSERT_GE(d, 0);
  hid_t s = H5Dget_space(d);
  hsize_t dims[2] = {0, 1};
  const int rank = H5Sget_simple_extent_dims(s, dims, nullptr);
  const std::size_t cols = rank == 2 ? dims[1] : 1;
  std::vector<double> v(dims[0] * cols);
  H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  v[row * cols + comp] = value;
  H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
}

void poke_ids(const std::string& file, std::size_t row, std::uint64_t value) {
  hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  hid_t d = H5Dopen2(f, "PartType0/ParticleIDs", H5P_DEFAULT);
  hid_t s = H5Dget_space(d);
  hsize_t n = 0;
  H5Sget_simple_extent_dims(s, &n, nullptr);
  std::vector<std::uint64_t> v(n);
  H5Dread(d, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  v[row] = value;
  H5Dwrite(d, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
}

void poke_attr(const std::string& file, const std::string& group, const std::string& name, double value) {
  hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  hid_t g = H5Gopen2(f, group.c_str(), H5P_DEFAULT);
  hid_t a = H5Aopen(g, name.c_str(), H5P_DEFAULT);
  H5Awrite(a, H5T_NATIVE_DOUBLE, &value);
  H5Aclose(a);
  H5Gclose(g);
  H5Fclose(f);
}

// Byte offset of a contiguous dataset's data in its file.
haddr_t data_offset(const std::string& file, const std::string& name) {
  hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  const haddr_t off = H5Dget_offset(d);
  H5Dclose(d);
  H5Fclose(f);
  return off;
}

}  // namespace

// ------------------------------------------------------------------ restarts

TEST_F(DataSafety, TimerWrittenRestartFilesContinueBitwise) {
  const std::string p = evrard();
  // A run to t = 0.3 with timer checkpoints, then continued to 0.5
  // from each timer-written file, against one uninterrupted run to 0.5.
  ASSERT_EQ(run("run " + p + " --set output.dir=" + path("full")).status, 0);
  for (const char* file : {"restart_0001.hdf5", "restart_0002.hdf5"}) {
    const std::string part = path(std::string("part_") + file);
    Result r = run("run " + p + " --set time.end=0.3 --set output.dir=" + part);
    ASSERT_EQ(r.status, 0) << r.err;
    ASSERT_TRUE(fs::exists(part + "/" + file));
    // Without --set output.dir the run continues in the folder that holds the file.
    r = run("run " + p + " --restart " + part + "/" + file);
    ASSERT_EQ(r.status, 0) << file << ": " << r.err;
    EXPECT_FALSE(fs::exists(path("default_out"))) << "restart wrote into the parameter file's output.dir";
    expect_same_run(path("full"), part, "snapshot_0005.hdf5");
  }
}

// output.checkpoint_wall_interval writes restart files by the wall clock (here after every
// step): they change nothing of the run (energy.txt as without them), the newest two are
// kept, and the run continues bitwise from one of them.
TEST_F(DataSafety, WallClockRestartFilesChangeNothingAndContinueBitwise) {
  const std::string p = evrard(500);
  const std::string base = "run " + p + " --set time.end=0.2 --set output.checkpoint_interval=0";
  ASSERT_EQ(run(base + " --set output.checkpoint_wall_interval=0 --set output.dir=" + path("plain")).status, 0);
  ASSERT_EQ(run(base + " --set output.checkpoint_wall_interval=1e-9 --set output.dir=" + path("wall")).status, 0);
  EXPECT_EQ(slurp(path("wall/energy.txt")), slurp(path("plain/energy.txt")));
  std::vector<std::string> restarts;
  for (const auto& e : fs::directory_iterator(path("wall")))
    if (e.path().filename().string().rfind("restart_", 0) == 0) restarts.push_back(e.path().filename().string());
  std::sort(restarts.begin(), restarts.end());
  ASSERT_EQ(restarts.size(), 2u);
  EXPECT_GT(restarts.front(), std::string("restart_0002.hdf5")) << "one restart file per step, the newest two kept";
  // Continue from the older of the two (written at the end of a step, between sync points).
  fs::copy(path("wall"), path("cont"), fs::copy_options::recursive);
  const Result r = run("run " + p + " --set time.end=0.2 --set output.dir=" + path("cont") +
                       " --set output.checkpoint_wall_interval=0 --restart " + path("cont/" + restarts.front()));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(path("cont/energy.txt")), slurp(path("plain/energy.txt")));
}

TEST_F(DataSafety, SigkillAtARandomMomentThenRestartFromTheNewestFileIsBitwise) {
  const std::string p = evrard(2000);
  const std::string args = " --set output.checkpoint_interval=0.05";
  ASSERT_EQ(run("run " + p + args + " --set output.dir=" + path("full")).status, 0);
  const std::string killed = path("killed");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string err = path("killed_stderr.txt");
    if (!freopen(err.c_str(), "w", stderr)) _exit(99);
    execl(emden_bin().c_str(), "emden", "run", p.c_str(), "--set", "output.checkpoint_interval=0.05", "--set",
          ("output.dir=" + killed).c_str(), static_cast<char*>(nullptr));
    _exit(98);
  }
  // Wait for the first restart file, then kill at a random moment of the run.
  for (int k = 0; k < 600 && !fs::exists(killed + "/restart_0001.hdf5"); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::mt19937 rng(std::random_device{}());
  std::this_thread::sleep_for(std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 400)(rng)));
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  if (WIFEXITED(st)) {  // finished before the kill: nothing to restart
    expect_same_run(path("full"), killed, "snapshot_0005.hdf5");
    return;
  }
  // The newest restart file by number.
  std::string newest;
  for (const auto& e : fs::directory_iterator(killed)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("restart_", 0) == 0 && e.path().extension() == ".hdf5" && n > newest) newest = n;
  }
  ASSERT_FALSE(newest.empty());
  // Killed after its last restart file (at time.end: nothing left to run)?  Then what it
  // wrote must already be the whole run.
  std::string last;
  for (const auto& e : fs::directory_iterator(path("full"))) {
    const std::string n = e.path().filename().string();
    if (n.rfind("restart_", 0) == 0 && e.path().extension() == ".hdf5" && n > last) last = n;
  }
  if (newest == last) {
    expect_same_run(path("full"), killed, "snapshot_0005.hdf5");
    return;
  }
  const Result r = run("run " + p + args + " --restart " + killed + "/" + newest);
  ASSERT_EQ(r.status, 0) << r.err;
  expect_same_run(path("full"), killed, "snapshot_0005.hdf5");
}

TEST_F(DataSafety, RestartRefusesChangedPhysicsAndTouchesNothing) {
  const std::string p = evrard();
  ASSERT_EQ(run("run " + p + " --set time.end=0.2 --set output.dir=" + path("a")).status, 0);
  const auto before = folder_contents(path("a"));
  const std::string file = path("a/restart_0001.hdf5");
  for (const std::string& change : {std::string("eos.gamma=1.4"), std::string("sph.kernel=\"quintic\""),
                                    std::string("gravity.G=2.0"), std::string("gravity.theta=0.7"),
                                    std::string("viscosity.switch=\"none\""), std::string("conductivity.enabled=false"),
                                    std::string("ic.particles=2000"), std::string("sph.hfact=1.3")}) {
    const std::string key = change.substr(0, change.find('='));
    expect_refused(run("run " + p + " --set " + change + " --restart " + file), {file, key, "physics"});
  }
  // Keys that may change.
  EXPECT_EQ(folder_contents(path("a")), before);
  const Result ok = run("run " + p + " --set time.end=0.3 --set run.threads=1 --set output.snapshot_interval=0.05 "
                                     "--restart " + file);
  EXPECT_EQ(ok.status, 0) << ok.err;
  // The changed snapshot interval took effect: 0.25 and 0.3 are snapshots 3 and 4.
  EXPECT_TRUE(fs::exists(path("a/snapshot_0004.hdf5")));
  EXPECT_NEAR(emden::read_initial_conditions(path("a/snapshot_0003.hdf5")).time, 0.25, 1e-14);
}

TEST_F(DataSafety, RestartWithEndTimeNotAfterTheFileIsRefused) {
  const std::string p = evrard();
  ASSERT_EQ(run("run " + p + " --set time.end=0.2 --set output.dir=" + path("a")).status, 0);
  const auto before = folder_contents(path("a"));
  for (const char* end : {"0.2", "0.1"})
    expect_refused(run("run " + p + " --set time.end=" + end + " --restart " + path("a/restart_0001.hdf5")),
                   {"time.end", "restart"});
  EXPECT_EQ(folder_contents(path("a")), before);
}

TEST_F(DataSafety, CorruptedRestartFilesAreRefused) {
  const std::string p = evrard();
  ASSERT_EQ(run("run " + p + " --set time.end=0.2 --set output.dir=" + path("a")).status, 0);
  const std::string good = path("a/restart_0001.hdf5");
  // One flipped bit in the middle of an array.
  fs::create_directories(path("b"));
  const std::string flipped = path("b/restart_0001.hdf5");
  fs::copy_file(good, flipped);
  {
    const haddr_t off = data_offset(flipped, "Restart/u");
    ASSERT_NE(off, HADDR_UNDEF);
    std::fstream f(flipped, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(static_cast<std::streamoff>(off + 8 * 37 + 3));
    char c = 0;
    f.read(&c, 1);
    c = static_cast<char>(c ^ 0x04);
    f.seekp(static_cast<std::streamoff>(off + 8 * 37 + 3));
    f.write(&c, 1);
  }
  expect_refused(run("run " + p + " --set time.end=0.3 --restart " + flipped), {flipped, "checksum", "Restart/u"});
  // A changed state attribute (the time).
  const std::string retimed = path("b/restart_0000.hdf5");
  fs::copy_file(path("a/restart_0000.hdf5"), retimed);
  poke_attr(retimed, "Restart", "time", 0.1000001);
  expect_refused(run("run " + p + " --set time.end=0.3 --restart " + retimed), {retimed, "checksum"});
}

// ------------------------------------------------------------------ output folders

TEST_F(DataSafety, AnotherRunsFolderIsRefusedUnlessOverwrite) {
  const std::string p = evrard();
  ASSERT_EQ(run("run " + p + " --set time.end=0.4 --set output.dir=" + path("a")).status, 0);
  const auto before = folder_contents(path("a"));
  expect_refused(run("run " + p + " --set time.end=0.1 --set output.dir=" + path("a")),
                 {"output.dir", "another run", "--overwrite"});
  EXPECT_EQ(folder_contents(path("a")), before);
  // --overwrite replaces the older run: nothing of it is left beside the new one.
  const Result r = run("run " + p + " --set time.end=0.1 --set output.dir=" + path("a") + " --overwrite");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(path("a/snapshot_0001.hdf5")));
  EXPECT_FALSE(fs::exists(path("a/snapshot_0002.hdf5")));
  EXPECT_FALSE(fs::exists(path("a/restart_0003.hdf5")));
  EXPECT_TRUE(fs::exists(path("a/restart_0000.hdf5")));
  // The key works as the flag does.
  EXPECT_EQ(run("run " + p + " --set time.end=0.1 --set output.overwrite=true --set output.dir=" + path("a")).status, 0);
}

// A folder copied without its lock, or whose lock was deleted, is still its run's: a restart
// from one of its restart files continues it and keeps every earlier snapshot and energy row;
// a restart of another run into it is refused naming both runs, never advising --overwrite,
// and leaves no lock file behind.
TEST_F(DataSafety, ARestartRecognisesItsRunWithoutTheLock) {
  const std::string p = evrard();
  ASSERT_EQ(run("run " + p + " --set time.end=0.3 --set output.dir=" + path("a")).status, 0);
  fs::remove(path("a/emden.lock"));
  const std::string energy_before = slurp(path("a/energy.txt"));
  const Result r = run("run " + p + " --set time.end=0.4 --set output.dir=" + path("a") + " --restart " +
                       path("a/restart_0002.hdf5"));
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* f : {"a/snapshot_0000.hdf5", "a/snapshot_0001.hdf5", "a/snapshot_0002.hdf5", "a/snapshot_0004.hdf5"})
    EXPECT_TRUE(fs::exists(path(f))) << f;
  // summary.json: the run's totals over both processes, and this process's own wall time.
  const nlohmann::json sum = nlohmann::json::parse(slurp(path("a/summary.json")));
  EXPECT_EQ(sum["runs"], 2);
  EXPECT_GT(sum["wall_s"].get<double>(), sum["wall_s_this_run"].get<double>());
  EXPECT_GT(sum["h_iterations_per_particle"].get<double>(), 0.0);
  const std::string energy_after = slurp(path("a/energy.txt"));
  EXPECT_EQ(energy_after.compare(0, energy_before.size() / 2, energy_before, 0, energy_before.size() / 2), 0)
      << "the earlier energy rows are kept";
  // Another run's folder, its lock deleted: refused, untouched, no lock left.
  ASSERT_EQ(run("run " + p + " --set time.end=0.1 --set output.dir=" + path("b")).status, 0);
  fs::remove(path("b/emden.lock"));
  const auto before = folder_contents(path("b"));
  const Result other = run("run " + p + " --set time.end=0.4 --set output.dir=" + path("b") + " --restart " +
                           path("a/restart_0002.hdf5"));
  expect_refused(other, {"output.dir", "another run"});
  EXPECT_EQ(other.err.find("--overwrite"), std::string::npos) << other.err;
  EXPECT_EQ(folder_contents(path("b")), before);
  EXPECT_FALSE(fs::exists(path("b/emden.lock")));
}

// The initial state is checked before anything is written: a value the range checks accept
// but that makes the state non-finite, code units that overflow, or more outputs than any
// disk holds are refused (exit 2) naming the key, and the output folder stays empty.
TEST_F(DataSafety, AnInitialStateTheRunCannotSurviveIsRefusedBeforeWriting) {
  const std::string p = evrard(500);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--set ic.mass=1e300", "ic.mass"},
      {"--set units.mass_g=1e300", "units.mass_g"},
      {"--set units.length_cm=1e-300", "units.length_cm"},
      {"--set time.end=1e300", "output.snapshot_interval"},
  };
  int k = 0;
  for (const auto& [set, key] : cases) {
    const std::string out = path("init" + std::to_string(k++));
    expect_refused(run("run " + p + " " + set + " --set output.dir=" + out), {key});
    EXPECT_TRUE(!fs::exists(out) || fs::is_empty(out)) << set;
  }
}

// A restart mends energy.txt: a row of the restart step cut short by a crash is written
// again (no gap; the file equals that of a restart from the intact file), and a garbage
// file gets its header back.
TEST_F(DataSafety, ARestartMendsEnergyTxt) {
  const std::string p = evrard(500);
  ASSERT_EQ(run("run " + p + " --set time.end=0.2 --set output.dir=" + path("a")).status, 0);
  std::string newest;
  for (const auto& e : fs::directory_iterator(path("a")))
    if (e.path().filename().string().rfind("restart_", 0) == 0) newest = std::max(newest, e.path().filename().string());
  ASSERT_FALSE(newest.empty());
  for (const char* d : {"intact", "cut", "garbage"}) fs::copy(path("a"), path(d), fs::copy_options::recursive);
  {  // the last row (the restart step's) half written
    std::string text = slurp(path("cut/energy.txt"));
    const std::size_t last = text.rfind('\n', text.size() - 2);
    text.resize(last + 1 + (text.size() - last - 1) / 2);
    write("cut/energy.txt", text);
  }
  write("garbage/energy.txt", "not an energy file\n1 2 3\n");
  for (const char* d : {"intact", "cut", "garbage"}) {
    const Result r = run("run " + p + " --set time.end=0.25 --set output.dir=" + path(d) + " --restart " +
                         path(std::string(d) + "/" + newest));
    ASSERT_EQ(r.status, 0) << d << ": " << r.err;
  }
  EXPECT_EQ(slurp(path("cut/energy.txt")), slurp(path("intact/energy.txt")));
  const std::string g = slurp(path("garbage/energy.txt"));
  EXPECT_EQ(g.rfind("# time step dt E_kin", 0), 0u) << g;
  EXPECT_EQ(g.find("not an energy file"), std::string::npos) << g;
  EXPECT_NE(g.find('\n', g.find('\n') + 1), std::string::npos) << "rows after the header: " << g;
}

TEST_F(DataSafety, ASecondRunIsLockedOut) {
  const std::string p = evrard();
  fs::create_directories(path("busy"));
  // Hold the folder's lock as a running emden would.
  const int fd = ::open(path("busy/emden.lock").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(flock(fd, LOCK_EX | LOCK_NB), 0);
  const std::string text = "pid 424242\nrun_id 0123456789abcdef\n";
  ASSERT_EQ(::write(fd, text.data(), text.size()), static_cast<ssize_t>(text.size()));
  expect_refused(run("run " + p + " --set time.end=0.1 --set output.dir=" + path("busy") + " --overwrite"),
                 {"output.dir", path("busy"), "424242"});
  ::close(fd);
  EXPECT_EQ(run("run " + p + " --set time.end=0.1 --set output.dir=" + path("busy")).status, 0);
}

// A running run whose emden.lock was deleted still holds its folder (the folder itself is
// locked): --overwrite is refused instead of replacing the running run's files.
TEST_F(DataSafety, ARunningRunsFolderStaysLockedWhenItsLockFileIsDeleted) {
  const std::string p = evrard();
  fs::create_directories(path("busy"));
  const int fd = ::open(path("busy").c_str(), O_RDONLY | O_DIRECTORY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(flock(fd, LOCK_EX | LOCK_NB), 0);
  write("busy/energy.txt", "# a running run's rows\n");
  expect_refused(run("run " + p + " --set time.end=0.1 --set output.dir=" + path("busy") + " --overwrite"),
                 {"output.dir", "in use by another run"});
  EXPECT_EQ(slurp(path("busy/energy.txt")), "# a running run's rows\n");
  EXPECT_FALSE(fs::exists(path("busy/emden.lock")));
  ::close(fd);
  EXPECT_EQ(run("run " + p + " --set time.end=0.1 --set output.dir=" + path("busy") + " --overwrite").status, 0);
}

// ------------------------------------------------------------------ write failures

TEST_F(DataSafety, FullDiskFailsTheRunAndKeepsEarlierFiles) {
  // A file-size limit below one snapshot's size (SIGXFSZ ignored: writes fail with EFBIG).
  Continued c;
  ASSERT_NO_FATAL_FAILURE(continue_under_file_limit("0.3", 100, c));
  const Result& r = c.run;
  const auto& before = c.before;
  expect_refused(r, {"snapshot_0002.hdf5", "File too large"}, 1);
  EXPECT_EQ(r.err.rfind("emden: error: ", 0), 0u) << r.err;
  for (const auto& [name, bytes] : before)
    if (name != "energy.txt" && name != "emden.lock") {
      EXPECT_EQ(folder_contents(path("a"))[name], bytes) << name;
    }
  EXPECT_FALSE(fs::exists(path("a/snapshot_0002.hdf5")));
  EXPECT_FALSE(fs::exists(path("a/snapshot_0002.hdf5.tmp")));
}

TEST_F(DataSafety, AFailedRestartWriteFailsTheRunAndKeepsEarlierFiles) {
  // HDF5 files are written straight to disk (sec2 driver, HDF5's exit handler off): the
  // biggest file failing part-way must still end the run with exit 1 and one line.
  // Snapshots (~190 kB) fit under a 300 kB file-size limit, restart files (~500 kB) do not
  // (system() runs /bin/sh, whose ulimit -f may count 512-byte blocks: 600 of them).
  Continued c;
  ASSERT_NO_FATAL_FAILURE(continue_under_file_limit("0.2", 600, c));
  const Result& r = c.run;
  expect_refused(r, {"restart_0001.hdf5", "File too large"}, 1);
  EXPECT_EQ(folder_contents(path("a"))["restart_0000.hdf5"], c.before.at("restart_0000.hdf5"));
  EXPECT_TRUE(fs::exists(path("a/snapshot_0002.hdf5")));
  EXPECT_FALSE(fs::exists(path("a/restart_0001.hdf5")));
  EXPECT_FALSE(fs::exists(path("a/restart_0001.hdf5.tmp")));
  // The earlier restart file still continues the run.
  const Result ok = run("run " + c.params + " --set time.end=0.2 --restart " + path("a/restart_0000.hdf5"));
  EXPECT_EQ(ok.status, 0) << ok.err;
}

TEST(EnergyLog, AFailedWriteIsARunFailure) {
  // /dev/full accepts the open and fails every write with ENOSPC.
  emden::EnergyLog log;
  EXPECT_THROW(log.open("/dev/full", "# time step", false), emden::RunFailure);
}

// ------------------------------------------------------------------ bad input

TEST_F(DataSafety, BadValuesInAnInitialConditionFileAreRefused) {
  const std::string p = evrard(500);
  const std::string good = path("good.hdf5");
  ASSERT_EQ(run("ic " + p + " -o " + good).status, 0);
  struct Case {
    const char* name;
    std::function<void(const std::string&)> spoil;
    std::vector<std::string> mention;
  };
  const std::vector<Case> cases = {
      {"nan", [](const std::string& f) { poke_dataset(f, "PartType0/Coordinates", 7, 1, NAN); }, {"Coordinates", "row 7"}},
      {"inf", [](const std::string& f) { poke_dataset(f, "PartType0/Velocities", 9, 2, INFINITY); }, {"Velocities", "row 9"}},
      {"negu", [](const std::string& f) { poke_dataset(f, "PartType0/InternalEnergy", 3, 0, -0.5); }, {"InternalEnergy", "row 3", "negative"}},
      {"zerou", [](const std::string& f) { poke_dataset(f, "PartType0/InternalEnergy", 4, 0, 0.0); }, {"InternalEnergy", "row 4"}},
      {"nanh", [](const std::string& f) { poke_dataset(f, "PartType0/SmoothingLength", 5, 0, NAN); }, {"SmoothingLength", "row 5"}},
      {"dup", [](const std::string& f) { poke_ids(f, 11, 5); }, {"ParticleIDs", "ParticleID 5"}},
      {"tnan", [](const std::string& f) { poke_attr(f, "Header", "Time", NAN); }, {"Header/Time"}},
      {"tlate", [](const std::string& f) { poke_attr(f, "Header", "Time", 0.5); }, {"Header/Time", "time.end"}},
  };
  for (const Case& c : cases) {
    const std::string f = path(std::string(c.name) + ".hdf5");
    fs::copy_file(good, f);
    c.spoil(f);
    std::vector<std::string> m = c.mention;
    m.push_back(f);
    m.push_back("ic.file");
    const std::string out = path(std::string("out_") + c.name);
    expect_refused(run("run " + p + " --set ic.generator=\"file\" --set ic.file=" + f + " --set output.dir=" + out), m);
    EXPECT_FALSE(fs::exists(out)) << c.name << ": the output folder was created";
  }
}

TEST_F(DataSafety, FewerParticlesThanTheNeighbourNumberAreRefused) {
  const std::string p = evrard();
  expect_refused(run("run " + p + " --set ic.particles=5"), {"neighbour number", "ic.particles"});
  expect_refused(run("run " + p + " --set sph.hfact=8.0"), {"neighbour number", "sph.hfact"});
  EXPECT_FALSE(fs::exists(path("default_out")));
}

TEST_F(DataSafety, FolderAsParameterFileHugeParticleCountAndUnwritableIcOutput) {
  expect_refused(run("run " + dir_), {dir_, "folder"});
  const std::string p = evrard();
  expect_refused(run("run " + p + " --set ic.particles=1000000000000"), {"ic.particles", "GB", "memory"});
  expect_refused(run("ic " + p + " -o " + dir_ + "/no/such/folder/ic.hdf5"), {"-o", "/no/such/folder"});
  expect_refused(run("ic " + p + " -o " + dir_), {"-o", "folder"});
}

TEST_F(DataSafety, NegativeInternalEnergyStopsTheRunNamingParticles) {
  // A cold sphere expanding so fast that one step's pdV work exceeds its u
  // (du/dt = -(gamma - 1) u div v with div v = 90, dt = 0.05): u would turn negative.
  const std::string p = evrard(500);
  const std::string f = path("hot.hdf5");
  ASSERT_EQ(run("ic " + p + " --set gravity.enabled=false -o " + f).status, 0);
  {
    emden::InitialConditions ic = emden::read_initial_conditions(f);
    hid_t h = H5Fopen(f.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    hid_t d = H5Dopen2(h, "PartType0/Velocities", H5P_DEFAULT);
    std::vector<double> v(3 * ic.particles.size());
    for (std::size_t i = 0; i < ic.particles.size(); ++i)
      for (int a = 0; a < 3; ++a) v[3 * i + a] = 30.0 * ic.particles.pos[i][a];
    H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    H5Dclose(d);
    H5Fclose(h);
  }
  const Result r = run("run " + p + " --set gravity.enabled=false --set ic.generator=\"file\" --set ic.file=" + f +
                       " --set time.end=0.05 --set output.dir=" + path("neg"));
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("negative internal energy"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("time.energy_factor"), std::string::npos) << r.err;
  // With the energy criterion the same run goes through with u > 0.
  const Result ok = run("run " + p + " --set gravity.enabled=false --set ic.generator=\"file\" --set ic.file=" + f +
                        " --set time.end=0.05 --set time.energy_factor=0.3 --set output.dir=" + path("pos"));
  EXPECT_EQ(ok.status, 0) << ok.err;
}

TEST_F(DataSafety, AnUnconvergedSmoothingLengthStopsTheRun) {
  // One evaluation cannot meet a 1e-10 tolerance from the generator's guess of h.
  const std::string p = evrard(500);
  const Result r = run("run " + p + " --set sph.h_max_iterations=1 --set sph.h_tolerance=1e-10 --set output.dir=" +
                       path("h"));
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("did not converge"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("first IDs:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("sph.h_max_iterations = 1"), std::string::npos) << r.err;
}

// ------------------------------------------------------------------ signals

TEST_F(DataSafety, SignalsDuringRelaxationStopPromptlyWithoutWriting) {
  // The polytrope's relaxation stage runs for seconds before t = 0.
  const std::string p = write("poly.toml", "[ic]\ngenerator = \"polytrope\"\nparticles = 3000\nrelax_time = 50.0\n\n"
                                           "[gravity]\nenabled = true\n\n[eos]\ngamma = 1.6666666666666667\n\n"
                                           "[conductivity]\nenabled = false\n\n[time]\nend = 1.0\n\n[output]\ndir = \"" +
                                           path("poly") + "\"\n");
  for (const auto& [sig, code] : {std::pair<const char*, int>{"TERM", 143}, {"HUP", 129}, {"INT", 130}}) {
    const Result r = run("run " + p, std::string("timeout --preserve-status -s ") + sig + " 1.5 ");
    EXPECT_EQ(r.status, code) << sig << ": " << r.err;
    EXPECT_NE(r.err.find("no checkpoint"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(path("poly")));
  }
}
