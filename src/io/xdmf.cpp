// XDMF files beside the snapshots; see xdmf.hpp.
#include "io/xdmf.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include "particles/particles.hpp"

namespace emden {

namespace {

namespace fs = std::filesystem;

struct XField {
  const char* dataset;
  int components;          // 1 scalar, 3 vector
  const char* number_type; // XDMF NumberType
  int precision;           // bytes
};

// The registry's snapshot fields that ParaView lists first (it colours by the first one);
// every other snapshot field follows in the registry's order.
constexpr Field kShownFirst[] = {Field::rho, Field::h, Field::u, Field::vel, Field::pressure, Field::potential};

// The Attributes of a snapshot: every PartType0 dataset except Coordinates (the Geometry).
std::vector<XField> xdmf_fields(bool gravity) {
  std::vector<XField> out;
  auto add = [&](const FieldInfo& f) {
    if (!f.has(kSnapshot) || f.id == Field::pos || (f.has(kGravityOnly) && !gravity)) return;
    for (const XField& x : out)
      if (x.dataset == std::string(f.dataset)) return;
    const bool integer = f.element != ElementType::Float64;
    const int bytes = f.element == ElementType::Int32 ? 4 : 8;
    out.push_back({f.dataset, f.components,
                   integer ? (f.element == ElementType::UInt64 ? "UInt" : "Int") : "Float", bytes});
  };
  for (Field f : kShownFirst) add(field_info(f));
  for (const FieldInfo& f : kFields) add(f);
  return out;
}

std::string base_name(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

std::string dir_name(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string fmt_double(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

void write_text_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("cannot create " + tmp + ": " + std::strerror(errno));
    out << text;
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw std::runtime_error("cannot write " + tmp);
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot rename " + tmp + " to " + path + ": " + std::strerror(err));
  }
}

const char* kHead =
    "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n"
    "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
    "<Xdmf xmlns:xi=\"http://www.w3.org/2001/XInclude\" Version=\"2.0\">\n"
    "  <Domain>\n";
const char* kTail =
    "  </Domain>\n"
    "</Xdmf>\n";

// The <Grid> element of one snapshot, indented by `indent` spaces.
std::string grid_text(const std::string& hdf5_name, std::size_t n, double time, bool gravity,
                      const std::string& indent) {
  const std::string file = xml_escape(hdf5_name);
  const std::string N = std::to_string(n);
  std::ostringstream o;
  const std::string i1 = indent, i2 = indent + "  ", i3 = indent + "    ";
  o << i1 << "<Grid Name=\"" << file << "\" GridType=\"Uniform\">\n";
  o << i2 << "<Time Value=\"" << fmt_double(time) << "\"/>\n";
  // (the connectivity 0..N-1 is what makes each particle a cell for ParaView's Xdmf3 readers)
  o << i2 << "<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << N << "\" NodesPerElement=\"1\">\n";
  o << i3 << "<DataItem Dimensions=\"" << N << "\" NumberType=\"UInt\" Precision=\""
    << (n < (std::size_t{1} << 32) ? 4 : 8) << "\" Format=\"HDF\">" << file << ":/Xdmf/Connectivity</DataItem>\n";
  o << i2 << "</Topology>\n";
  o << i2 << "<Geometry GeometryType=\"XYZ\">\n";
  o << i3 << "<DataItem Dimensions=\"" << N << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">"
    << file << ":/PartType0/Coordinates</DataItem>\n";
  o << i2 << "</Geometry>\n";
  for (const XField& f : xdmf_fields(gravity)) {
    o << i2 << "<Attribute Name=\"" << f.dataset << "\" AttributeType=\""
      << (f.components == 3 ? "Vector" : "Scalar") << "\" Center=\"Node\">\n";
    o << i3 << "<DataItem Dimensions=\"" << N << (f.components == 3 ? " 3" : "") << "\" NumberType=\""
      << f.number_type << "\" Precision=\"" << f.precision << "\" Format=\"HDF\">" << file
      << ":/PartType0/" << f.dataset << "</DataItem>\n";
    o << i2 << "</Attribute>\n";
  }
  o << i1 << "</Grid>\n";
  return o.str();
}

// snapshot_<digits>.<ext> -> digits as a number, or -1.
long long snapshot_number(const std::string& name, const std::string& ext) {
  const std::string pre = "snapshot_";
  if (name.size() <= pre.size() + ext.size() || name.compare(0, pre.size(), pre) != 0 ||
      name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
    return -1;
  const std::string digits = name.substr(pre.size(), name.size() - pre.size() - ext.size());
  if (digits.empty() || digits.size() > 12) return -1;
  for (char c : digits)
    if (!std::isdigit(static_cast<unsigned char>(c))) return -1;
  return std::stoll(digits);
}

}  // namespace

bool is_run_snapshot_name(const std::string& path) { return snapshot_number(base_name(path), ".hdf5") >= 0; }

std::string snapshot_xdmf_text(const std::string& hdf5_name, std::size_t n, double time, bool gravity) {
  return std::string(kHead) + grid_text(hdf5_name, n, time, gravity, "    ") + kTail;
}

void write_snapshot_xdmf(const std::string& hdf5_path, std::size_t n, double time, bool gravity) {
  std::string xmf = hdf5_path;
  if (xmf.size() > 5 && xmf.compare(xmf.size() - 5, 5, ".hdf5") == 0) xmf.resize(xmf.size() - 5);
  xmf += ".xmf";
  write_text_atomically(xmf, snapshot_xdmf_text(base_name(hdf5_path), n, time, gravity));
}

void write_xdmf_series(const std::string& hdf5_path) {
  const std::string dir = dir_name(hdf5_path);
  std::vector<std::pair<long long, std::string>> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const long long k = snapshot_number(name, ".xmf");
    if (k >= 0 && e.is_regular_file()) files.emplace_back(k, e.path().string());
  }
  if (ec) throw std::runtime_error("cannot list " + dir + ": " + ec.message());
  std::sort(files.begin(), files.end());
  std::ostringstream o;
  o << kHead << "    <Grid Name=\"snapshots\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const auto& [k, path] : files) {
    (void)k;
    std::ifstream in(path, std::ios::binary);
    std::stringstream buf;
    buf << in.rdbuf();
    const std::string text = buf.str();
    // The <Grid> element that snapshot_xdmf_text wrote (one per file), re-indented.
    const std::size_t a = text.find("<Grid ");
    const std::size_t b = text.rfind("</Grid>");
    if (!in || a == std::string::npos || b == std::string::npos || b < a) continue;  // not ours
    std::size_t line_start = text.rfind('\n', a);
    line_start = line_start == std::string::npos ? 0 : line_start + 1;
    std::istringstream lines(text.substr(line_start, b + 7 - line_start));
    std::string line;
    while (std::getline(lines, line)) o << "  " << line << "\n";
  }
  o << "    </Grid>\n" << kTail;
  write_text_atomically(dir + "/snapshots.xmf", o.str());
}

}  // namespace emden
