// XDMF files beside run snapshots (src/io/xdmf.cpp): a strict XML check written here (a
// small parser that accepts only well-formed XML: one root, matched tags, quoted unique
// attributes, known entities), the XDMF structure ParaView's readers need, every DataItem
// pointing at an existing dataset of the right shape and type, the series file, and, where
// Debian's ParaView (pvpython) is installed, ParaView itself opening the series.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <stdlib.h>

#include <cctype>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "io/snapshot.hpp"
#include "io/xdmf.hpp"
#include "test_files.hpp"

using namespace emden;

namespace {

using emden_test::slurp;

namespace fs = std::filesystem;

using emden_test::TempDir;


// ---------------------------------------------------------------- a strict XML parser

struct Node {
  std::string name;
  std::map<std::string, std::string> attrs;
  std::string text;
  std::vector<std::unique_ptr<Node>> kids;
  std::vector<const Node*> all(const std::string& n) const {
    std::vector<const Node*> r;
    for (const auto& k : kids)
      if (k->name == n) r.push_back(k.get());
    return r;
  }
};

struct XmlError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Parser {
 public:
  explicit Parser(const std::string& s) : s_(s) {}
  std::unique_ptr<Node> document() {
    if (s_.compare(0, 5, "<?xml") == 0) skip_past("?>");
    ws();
    if (s_.compare(i_, 9, "<!DOCTYPE") == 0) {
      skip_past("]>");  // our DOCTYPE has an empty internal subset "[]"
    }
    ws();
    auto root = element();
    ws();
    while (s_.compare(i_, 4, "<!--") == 0) { skip_past("-->"); ws(); }
    if (i_ != s_.size()) fail("content after the root element");
    return root;
  }

 private:
  const std::string& s_;
  std::size_t i_ = 0;
  [[noreturn]] void fail(const std::string& why) {
    throw XmlError("XML error at byte " + std::to_string(i_) + ": " + why);
  }
  void ws() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\t' || s_[i_] == '\r')) ++i_;
  }
  void skip_past(const char* end) {
    const std::size_t k = s_.find(end, i_);
    if (k == std::string::npos) fail(std::string("missing ") + end);
    i_ = k + std::strlen(end);
  }
  static bool name_char(char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == ':' || c == '-' || c == '.';
  }
  std::string name() {
    const std::size_t a = i_;
    if (i_ >= s_.size() || !(std::isalpha(static_cast<unsigned char>(s_[i_])) || s_[i_] == '_'))
      fail("expected a name");
    while (i_ < s_.size() && name_char(s_[i_])) ++i_;
    return s_.substr(a, i_ - a);
  }
  std::string unescape(const std::string& t) {
    std::string o;
    for (std::size_t k = 0; k < t.size(); ++k) {
      if (t[k] == '<') fail("'<' in text or attribute");
      if (t[k] != '&') { o += t[k]; continue; }
      const std::size_t e = t.find(';', k);
      if (e == std::string::npos) fail("unterminated entity");
      const std::string ent = t.substr(k + 1, e - k - 1);
      if (ent == "amp") o += '&';
      else if (ent == "lt") o += '<';
      else if (ent == "gt") o += '>';
      else if (ent == "quot") o += '"';
      else if (ent == "apos") o += '\'';
      else fail("unknown entity &" + ent + ";");
      k = e;
    }
    return o;
  }
  std::unique_ptr<Node> element() {
    if (i_ >= s_.size() || s_[i_] != '<') fail("expected '<'");
    ++i_;
    auto n = std::make_unique<Node>();
    n->name = name();
    for (;;) {
      const std::size_t before = i_;
      ws();
      if (i_ >= s_.size()) fail("unterminated start tag");
      if (s_.compare(i_, 2, "/>") == 0) { i_ += 2; return n; }
      if (s_[i_] == '>') { ++i_; break; }
      if (i_ == before) fail("attributes must be separated by white space");
      const std::string a = name();
      if (i_ >= s_.size() || s_[i_] != '=') fail("expected '=' after attribute " + a);
      ++i_;
      if (i_ >= s_.size() || (s_[i_] != '"' && s_[i_] != '\'')) fail("attribute " + a + " not quoted");
      const char q = s_[i_++];
      const std::size_t e = s_.find(q, i_);
      if (e == std::string::npos) fail("unterminated attribute value");
      if (n->attrs.count(a)) fail("attribute " + a + " repeated");
      n->attrs[a] = unescape(s_.substr(i_, e - i_));
      i_ = e + 1;
    }
    for (;;) {
      const std::size_t lt = s_.find('<', i_);
      if (lt == std::string::npos) fail("missing </" + n->name + ">");
      n->text += unescape(s_.substr(i_, lt - i_));
      i_ = lt;
      if (s_.compare(i_, 4, "<!--") == 0) { skip_past("-->"); continue; }
      if (s_.compare(i_, 2, "</") == 0) {
        i_ += 2;
        const std::string close = name();
        if (close != n->name) fail("</" + close + "> closes <" + n->name + ">");
        ws();
        if (i_ >= s_.size() || s_[i_] != '>') fail("expected '>'");
        ++i_;
        return n;
      }
      n->kids.push_back(element());
    }
  }
};

std::unique_ptr<Node> parse(const std::string& text) { return Parser(text).document(); }

std::string trim(const std::string& s) {
  const std::size_t a = s.find_first_not_of(" \n\t\r");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \n\t\r") - a + 1);
}

// ---------------------------------------------------------------- snapshots to describe

Particles star(std::size_t n) {
  Particles p;
  p.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = 0.37 * i, r = std::cbrt((i + 0.5) / n);
    p.pos[i] = {r * std::cos(t), r * std::sin(t), r * std::cos(1.7 * t)};
    p.vel[i] = {0.1 * i, 0, -0.1};
    p.mass[i] = 1.0 / n;
    p.u[i] = 0.05;
    p.id[i] = i + 1;
    p.h[i] = 0.1;
    p.rho[i] = 1.0 + i;  // range [1, n]
    p.pressure[i] = 0.1 * p.rho[i];
    p.acc[i] = {0, 0, 0};
    p.alpha[i] = 1.0;
    p.potential[i] = -1.0;
    p.acc_grav[i] = {0, 0, 0};
  }
  return p;
}

SnapshotMeta meta_at(double t) {
  SnapshotMeta m;
  m.time = t;
  m.kernel_name = "cubic";
  m.kernel_support = 2.0;
  m.units = {6.957e10, 1.98841e33, 1594.0};
  m.gravity = true;
  m.parameters = {{"eos.gamma", "1.6666666666666667"}};
  return m;
}

// Shape and class of dataset `path` ("/PartType0/Density") in file.
bool dataset_info(const std::string& file, const std::string& path, std::vector<hsize_t>& dims,
                  H5T_class_t& cls, std::size_t& size, bool& is_unsigned) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return false;
  const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) { H5Fclose(f); return false; }
  const hid_t s = H5Dget_space(d);
  dims.assign(H5Sget_simple_extent_ndims(s), 0);
  H5Sget_simple_extent_dims(s, dims.data(), nullptr);
  const hid_t t = H5Dget_type(d);
  cls = H5Tget_class(t);
  size = H5Tget_size(t);
  is_unsigned = cls == H5T_INTEGER && H5Tget_sign(t) == H5T_SGN_NONE;
  H5Tclose(t);
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
  return true;
}

// Every structural rule of one <Grid> of a snapshot of n particles in `dir`.
void check_grid(const Node& g, const std::string& dir, std::size_t n, double time, bool gravity) {
  EXPECT_EQ(g.attrs.at("GridType"), "Uniform");
  auto times = g.all("Time");
  ASSERT_EQ(times.size(), 1u);
  EXPECT_EQ(std::stod(times[0]->attrs.at("Value")), time);
  auto topo = g.all("Topology");
  ASSERT_EQ(topo.size(), 1u);
  EXPECT_EQ(topo[0]->attrs.at("TopologyType"), "Polyvertex");
  EXPECT_EQ(topo[0]->attrs.at("NumberOfElements"), std::to_string(n));
  auto geo = g.all("Geometry");
  ASSERT_EQ(geo.size(), 1u);
  EXPECT_EQ(geo[0]->attrs.at("GeometryType"), "XYZ");
  std::vector<const Node*> items = geo[0]->all("DataItem");
  ASSERT_EQ(items.size(), 1u);
  std::map<std::string, int> names;
  for (const Node* a : g.all("Attribute")) {
    ++names[a->attrs.at("Name")];
    EXPECT_EQ(a->attrs.at("Center"), "Node");
    const std::string type = a->attrs.at("AttributeType");
    EXPECT_TRUE(type == "Scalar" || type == "Vector") << type;
    auto di = a->all("DataItem");
    ASSERT_EQ(di.size(), 1u);
    EXPECT_EQ(di[0]->attrs.at("Dimensions"), std::to_string(n) + (type == "Vector" ? " 3" : ""));
    items.push_back(di[0]);
  }
  for (const auto& [name, count] : names) EXPECT_EQ(count, 1) << name << " repeated";
  for (const char* need : {"Density", "SmoothingLength", "InternalEnergy", "Velocities", "Pressure"})
    EXPECT_EQ(names.count(need), 1u) << need;
  EXPECT_EQ(names.count("Potential"), gravity ? 1u : 0u);
  for (const Node* di : items) {
    EXPECT_EQ(di->attrs.at("Format"), "HDF");
    const std::string ref = trim(di->text);
    const std::size_t colon = ref.find(':');
    ASSERT_NE(colon, std::string::npos) << ref;
    const std::string file = ref.substr(0, colon), dset = ref.substr(colon + 1);
    EXPECT_EQ(file.find('/'), std::string::npos) << "file names are relative to the .xmf: " << file;
    std::vector<hsize_t> dims;
    H5T_class_t cls = H5T_NO_CLASS;
    std::size_t size = 0;
    bool uns = false;
    ASSERT_TRUE(dataset_info(dir + "/" + file, dset, dims, cls, size, uns)) << ref << " does not exist";
    std::string want_dims;
    for (std::size_t k = 0; k < dims.size(); ++k) want_dims += (k ? " " : "") + std::to_string(dims[k]);
    EXPECT_EQ(di->attrs.at("Dimensions"), want_dims) << ref;
    EXPECT_EQ(di->attrs.at("Precision"), std::to_string(size)) << ref;
    EXPECT_EQ(di->attrs.at("NumberType"), cls == H5T_FLOAT ? "Float" : (uns ? "UInt" : "Int")) << ref;
  }
}

}  // namespace

TEST(Xdmf, RunSnapshotNames) {
  EXPECT_TRUE(is_run_snapshot_name("runs/a/snapshot_0000.hdf5"));
  EXPECT_TRUE(is_run_snapshot_name("snapshot_12345.hdf5"));
  EXPECT_FALSE(is_run_snapshot_name("runs/a/restart_0000.hdf5"));
  EXPECT_FALSE(is_run_snapshot_name("runs/a/snapshot_.hdf5"));
  EXPECT_FALSE(is_run_snapshot_name("runs/a/snapshot_00a1.hdf5"));
  EXPECT_FALSE(is_run_snapshot_name("ic.hdf5"));
}

TEST(Xdmf, StrictParserRejectsMalformedXml) {
  EXPECT_NO_THROW(parse("<a x=\"1\"><b/>t &amp; u</a>"));
  EXPECT_THROW(parse("<a><b></a></b>"), XmlError);
  EXPECT_THROW(parse("<a x=1/>"), XmlError);
  EXPECT_THROW(parse("<a x=\"1\" x=\"2\"/>"), XmlError);
  EXPECT_THROW(parse("<a>&nbsp;</a>"), XmlError);
  EXPECT_THROW(parse("<a/><b/>"), XmlError);
  EXPECT_THROW(parse("<a>"), XmlError);
}

TEST(Xdmf, SnapshotFilesAndSeriesAreStrictXdmfPointingAtTheData) {
  const TempDir tmp("emden_xdmf");
  const std::size_t n = 50;
  const Particles p = star(n);
  write_snapshot(tmp.file("snapshot_0000.hdf5"), p, meta_at(0.0));
  write_snapshot(tmp.file("snapshot_0001.hdf5"), p, meta_at(0.25));
  SnapshotMeta nograv = meta_at(0.5);
  nograv.gravity = false;
  write_snapshot(tmp.file("snapshot_0002.hdf5"), p, nograv);
  // Not a run snapshot: no XDMF file; an IC file named like one: none either.
  write_snapshot(tmp.file("other.hdf5"), p, meta_at(0.0));
  SnapshotMeta ic = meta_at(0.0);
  ic.initial_conditions = true;
  fs::create_directory(tmp.file("ics"));
  write_snapshot(tmp.file("ics/snapshot_0000.hdf5"), p, ic);
  EXPECT_FALSE(fs::exists(tmp.file("other.xmf")));
  EXPECT_FALSE(fs::exists(tmp.file("ics/snapshot_0000.xmf")));
  for (const auto& e : fs::directory_iterator(tmp.str()))
    EXPECT_NE(e.path().extension(), ".tmp") << e.path();

  const double times[] = {0.0, 0.25, 0.5};
  for (int k = 0; k < 3; ++k) {
    const std::string xmf = tmp.file("snapshot_000" + std::to_string(k) + ".xmf");
    ASSERT_TRUE(fs::exists(xmf));
    std::unique_ptr<Node> root;
    ASSERT_NO_THROW(root = parse(slurp(xmf))) << xmf;
    EXPECT_EQ(root->name, "Xdmf");
    EXPECT_EQ(root->attrs.at("Version"), "2.0");
    auto dom = root->all("Domain");
    ASSERT_EQ(dom.size(), 1u);
    auto grids = dom[0]->all("Grid");
    ASSERT_EQ(grids.size(), 1u);
    check_grid(*grids[0], tmp.str(), n, times[k], k < 2);
  }
  const std::string series = tmp.file("snapshots.xmf");
  ASSERT_TRUE(fs::exists(series));
  std::unique_ptr<Node> root;
  ASSERT_NO_THROW(root = parse(slurp(series)));
  auto dom = root->all("Domain");
  ASSERT_EQ(dom.size(), 1u);
  auto coll = dom[0]->all("Grid");
  ASSERT_EQ(coll.size(), 1u);
  EXPECT_EQ(coll[0]->attrs.at("GridType"), "Collection");
  EXPECT_EQ(coll[0]->attrs.at("CollectionType"), "Temporal");
  auto grids = coll[0]->all("Grid");
  ASSERT_EQ(grids.size(), 3u);
  for (int k = 0; k < 3; ++k) check_grid(*grids[k], tmp.str(), n, times[k], k < 2);
}

// ParaView itself (Debian's paraview + python3-paraview: pvpython).  Skipped with a reason
// where it is not installed.
// ParaView's three XDMF readers (Xdmf3ReaderS, its default Xdmf3ReaderT, the older
// XDMFReader) on one snapshot and on the series: every particle a point and a cell (the
// Polyvertex connectivity), the fields and the times.
TEST(Xdmf, ParaViewOpensTheSeries) {
  if (std::system("command -v pvpython > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "pvpython not installed (Debian packages paraview, python3-paraview): "
                    "ParaView check skipped";
  const TempDir tmp("emden_xdmf");
  const std::size_t n = 64;
  const Particles p = star(n);
  write_snapshot(tmp.file("snapshot_0000.hdf5"), p, meta_at(0.0));
  Particles q = p;
  for (double& r : q.rho) r *= 2;
  write_snapshot(tmp.file("snapshot_0001.hdf5"), q, meta_at(0.5));
  const std::string script = tmp.file("pv.py"), out = tmp.file("pv.txt");
  {
    std::ofstream s(script);
    s << "from paraview.simple import *\n"
         "def lines(reader, name, path, f):\n"
         "    r = reader(FileNames=[path]) if name == 'XDMFReader' else reader(FileName=[path])\n"
         "    times = list(r.TimestepValues) or [0.0]\n"
         "    f.write('%s %s times %d\\n' % (name, path.split('/')[-1], len(times)))\n"
         "    for t in times:\n"
         "        r.UpdatePipeline(t)\n"
         "        d = servermanager.Fetch(r)\n"
         "        while d.IsA('vtkMultiBlockDataSet'):\n"
         "            d = d.GetBlock(0)\n"
         "        rho = d.GetPointData().GetArray('Density').GetRange()\n"
         "        vel = d.GetPointData().GetArray('Velocities').GetNumberOfComponents()\n"
         "        f.write('%g %d %d %.17g %.17g %d\\n' % (t, d.GetNumberOfPoints(), d.GetNumberOfCells(), rho[0], rho[1], vel))\n"
         "with open(r'" << out << "', 'w') as f:\n"
         "    for name in ('Xdmf3ReaderS', 'Xdmf3ReaderT', 'XDMFReader'):\n"
         "        lines(globals()[name], name, r'" << tmp.file("snapshots.xmf") << "', f)\n"
         "        lines(globals()[name], name, r'" << tmp.file("snapshot_0001.xmf") << "', f)\n";
  }
  const std::string cmd = "cd '" + tmp.str() + "' && timeout 120 pvpython --force-offscreen-rendering '" +
                          script + "' > pv.log 2>&1";
  const int rc = std::system(cmd.c_str());
  ASSERT_EQ(rc, 0) << "pvpython failed:\n" << slurp(tmp.file("pv.log"));
  std::istringstream in(slurp(out));
  for (const char* reader : {"Xdmf3ReaderS", "Xdmf3ReaderT", "XDMFReader"}) {
    for (const char* file : {"snapshots.xmf", "snapshot_0001.xmf"}) {
      const bool series = std::string(file) == "snapshots.xmf";
      std::string name, fname, word;
      int nt = 0;
      in >> name >> fname >> word >> nt;
      EXPECT_EQ(name, reader);
      EXPECT_EQ(fname, file);
      ASSERT_EQ(nt, series ? 2 : 1) << reader << " " << file << "\n" << slurp(out);
      for (int k = 0; k < nt; ++k) {
        const int snap = series ? k : 1;
        double t = -1, lo = 0, hi = 0;
        long long np = 0, nc = 0;
        int ncomp = 0;
        in >> t >> np >> nc >> lo >> hi >> ncomp;
        if (series) {
          EXPECT_EQ(t, snap * 0.5) << reader;
        }
        EXPECT_EQ(np, static_cast<long long>(n)) << reader << " " << file;
        EXPECT_EQ(nc, static_cast<long long>(n)) << reader << " " << file << ": every particle a cell";
        EXPECT_EQ(lo, 1.0 * (snap + 1)) << reader;
        EXPECT_EQ(hi, static_cast<double>(n) * (snap + 1)) << reader;
        EXPECT_EQ(ncomp, 3) << reader;
      }
    }
  }
}
