// Restart files (restart.hpp).
#include "io/restart.hpp"

#include <cstdio>
#include <stdexcept>
#include <type_traits>

#include "io/atomic_write.hpp"
#include "io/hdf5_util.hpp"
#include "io/input_file.hpp"
#include "io/layout.hpp"
#include "util/params.hpp"

namespace emden {

using namespace io_detail;

namespace {

bool reserved_restart_name(const std::string& s) {
  return s == "time" || s == "dt" || s == "step" || s == "run_id" || s == "StateChecksum" || s == "MetaChecksum";
}

// Restart files carry a checksum of every array and of the state attributes, checked on
// reading, so that a corrupted file is refused instead of giving a silently different run.
// FNV-1a (64 bit) over the little-endian bytes of the values as stored.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "restart checksums assume little-endian memory");
std::uint64_t fnv1a64(const void* data, std::size_t bytes, std::uint64_t h = 1469598103934665603ull) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (std::size_t k = 0; k < bytes; ++k) h = (h ^ b[k]) * 1099511628211ull;
  return h;
}
template <class T>
std::string checksum_text(const std::vector<T>& v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx",
                static_cast<unsigned long long>(fnv1a64(v.data(), v.size() * sizeof(T))));
  return buf;
}
// checksum_text of the whole dataset when each rank holds its rows in rank order: the hash
// passed from rank to rank (FNV-1a runs through the bytes in order), on every rank.
template <class T>
std::string chained_checksum_text(const std::vector<T>& v, const Comm& comm) {
  std::uint64_t h = 1469598103934665603ull;
  if (comm.rank() > 0) h = comm.recv_u64(comm.rank() - 1);
  h = fnv1a64(v.data(), v.size() * sizeof(T), h);
  if (comm.rank() + 1 < comm.size()) comm.send_u64(h, comm.rank() + 1);
  h = comm.broadcast_u64(h, comm.size() - 1);
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return buf;
}
// The state attributes in one canonical text (hex floats: exact).
std::string state_checksum_text(const RestartState& st) {
  std::string text;
  char buf[96];
  std::snprintf(buf, sizeof buf, "time=%a dt=%a step=%lld run_id=", st.time, st.dt, static_cast<long long>(st.step));
  text += buf + st.run_id;
  for (const auto& [k, v] : st.clocks) {
    std::snprintf(buf, sizeof buf, "=%a;", v);
    text += " " + k + buf;
  }
  for (const auto& [k, v] : st.counters) text += " " + k + "=" + std::to_string(v) + ";";
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(fnv1a64(text.data(), text.size())));
  return buf;
}
// What the restart takes from the file besides /Restart: the run's parameters (as the
// literals they read back as), Header's time, kernel and box, the units and whether the run
// has gravity, in one canonical text (hex floats: exact).  Its checksum makes an edited
// Parameters attribute or Header refuse the file instead of changing the physics.
std::string meta_checksum_text(const SnapshotMeta& m) {
  std::string text;
  char buf[160];
  std::snprintf(buf, sizeof buf, "time=%a support=%a units=%a,%a,%a gravity=%d", m.time, m.kernel_support,
                m.units.length_cm, m.units.mass_g, m.units.time_s, m.gravity ? 1 : 0);
  text += buf;
  text += " kernel=" + m.kernel_name;
  if (m.box.periodic) {
    std::snprintf(buf, sizeof buf, " box=%a,%a,%a,%a,%a,%a", m.box.lo.x, m.box.lo.y, m.box.lo.z, m.box.hi.x,
                  m.box.hi.y, m.box.hi.z);
    text += buf;
  }
  for (const auto& [key, literal] : m.parameters) text += " " + key + "=" + literal + ";";
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(fnv1a64(text.data(), text.size())));
  return buf;
}
// meta's parameters as read_restart recovers them (render_value of the stored attribute).
SnapshotMeta as_read_back(const SnapshotMeta& meta) {
  SnapshotMeta m = meta;
  for (auto& kv : m.parameters) kv.second = render_value(parse_value(kv.second));
  return m;
}

template <class T>
void verify_checksum(hid_t g, const char* name, const std::vector<T>& v) {
  h5::Id d(h5::check_id(H5Dopen2(g, name, H5P_DEFAULT), std::string("cannot open Restart/") + name));
  if (!h5::has_attr(d, "Checksum")) throw h5::Error(std::string("Restart/") + name + " has no Checksum attribute");
  if (h5::read_attr_string(d, "Checksum") != checksum_text(v))
    throw h5::Error(std::string("checksum mismatch in Restart/") + name + ": the file is corrupted");
}

void write_restart_group(hid_t file, const Particles& p, const SnapshotMeta& meta, const RestartState& st,
                         const h5::Writers& w) {
  const std::size_t n = total_rows(p, w);
  p.for_each_field([&](const FieldInfo& f, const auto& a) {
    if (f.has(kRestart) && a.size() != p.size())
      throw std::runtime_error(std::string("particle array '") + f.name + "' has " + std::to_string(a.size()) +
                               " entries, expected " + std::to_string(p.size()));
  });
  for (const auto& [k, v] : st.clocks) {
    (void)v;
    if (k.empty() || reserved_restart_name(k) || st.counters.count(k))
      throw std::runtime_error("restart clock name '" + k + "' is empty, reserved or also a counter");
  }
  for (const auto& [k, v] : st.counters) {
    (void)v;
    if (k.empty() || reserved_restart_name(k))
      throw std::runtime_error("restart counter name '" + k + "' is empty or reserved");
  }

  h5::Id g = h5::create_group(file, "Restart");
  h5::write_attr_double(g, "time", st.time);
  h5::write_attr_double(g, "dt", st.dt);
  h5::write_attr_i64(g, "step", st.step);
  h5::write_attr_string(g, "run_id", st.run_id.empty() ? "unknown" : st.run_id);
  for (const auto& [k, v] : st.clocks) h5::write_attr_double(g, k, v);
  for (const auto& [k, v] : st.counters) h5::write_attr_i64(g, k, v);
  RestartState canon = st;
  if (canon.run_id.empty()) canon.run_id = "unknown";
  h5::write_attr_string(g, "StateChecksum", state_checksum_text(canon));
  h5::write_attr_string(g, "MetaChecksum", meta_checksum_text(as_read_back(meta)));
  p.for_each_field([&](const FieldInfo& f, const auto& a) {
    using T = typename std::decay_t<decltype(a)>::value_type;
    if (!f.has(kRestart)) return;
    h5::Id d = h5::write_rows(g, f.name, FileType<T>::file(), FileType<T>::mem(), first_row(a, w), field_dims<T>(n), w);
    h5::write_attr_string(d, "Checksum", w.total ? chained_checksum_text(a, w.comm) : checksum_text(a));
  });
}

std::string attr_literal(hid_t g, const h5::AttrInfo& a, bool& ok) {
  ok = a.count == 1;
  if (!ok) return "";
  switch (a.kind) {
    case h5::AttrKind::Integer: {
      const std::int64_t v = h5::read_attr_i64s(g, a.name)[0];
      if (a.size <= 4 && (v == 0 || v == 1)) return render_value(ParamValue(v == 1));
      return render_value(ParamValue(v));
    }
    case h5::AttrKind::Float: return render_value(ParamValue(h5::read_attr_double(g, a.name)));
    case h5::AttrKind::String: return render_value(ParamValue(h5::read_attr_string(g, a.name)));
    default: ok = false; return "";
  }
}

}  // namespace

void write_restart(const std::string& path, const Particles& p, const SnapshotMeta& meta,
                   const RestartState& st, const FileWriters& w) {
  try {
    check_meta(p, meta);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write restart file: " + e.what());
  }
  double bytes = snapshot_data_bytes(p, meta, w);
  p.for_each_field([&](const FieldInfo& f, const auto& a) {
    if (f.has(kRestart)) bytes += static_cast<double>(total_rows(p, w) * sizeof(a[0]));
  });
  write_atomically(path, "restart file", [&](hid_t f) {
    write_layout(f, p, meta, /*extras=*/false, w);
    write_restart_group(f, p, meta, st, w);
  }, w, bytes);
}

std::vector<std::pair<std::string, std::string>> read_restart_parameters(const std::string& path, const Comm& comm) {
  std::vector<std::pair<std::string, std::string>> out;
  read_on_every_rank<InputError>(comm, [&] {
    h5::Id file = open_input(path);
    try {
      if (!h5::is_group(file, "Restart")) throw h5::Error("not a restart file (no Restart group)");
      if (!h5::is_group(file, "Parameters")) throw h5::Error("no Parameters group");
      h5::Id g = h5::open_group(file, "Parameters");
      for (const h5::AttrInfo& a : h5::list_attrs(g)) {
        bool ok = false;
        std::string lit = attr_literal(g, a, ok);
        if (ok) out.emplace_back(a.name, std::move(lit));
      }
    } catch (const h5::Error& e) {
      throw InputError(path + ": " + e.what());
    }
  });
  return out;
}

void read_restart(const std::string& path, Particles& p, SnapshotMeta& meta, RestartState& st, const Comm& comm,
                  bool keep_slices, std::size_t* total) {
  // Read in parallel like IC files: each rank its slice of every field, then every rank
  // all of them; the checksums are verified on the whole arrays, on every rank.
  h5::Id file;
  read_on_every_rank<InputError>(comm, [&] { file = open_input(path); });
  try {
    if (!h5::is_group(file, "Restart")) throw h5::Error("not a restart file (no Restart group)");
    if (!h5::is_group(file, "Header")) throw h5::Error("no Header group");
    SnapshotMeta m;
    RestartState s;
    Particles q;
    {
      h5::Id hdr = h5::open_group(file, "Header");
      m.time = h5::read_attr_double(hdr, "Time");
      m.kernel_name = h5::read_attr_string(hdr, "Kernel");
      m.kernel_support = h5::read_attr_double(hdr, "KernelSupportRatio");
      read_box(hdr, m.box);
    }
    {
      h5::Id u = h5::open_group(file, "Units");
      m.units.length_cm = h5::read_attr_double(u, "UnitLength_in_cm");
      m.units.mass_g = h5::read_attr_double(u, "UnitMass_in_g");
      m.units.time_s = h5::read_attr_double(u, "UnitTime_in_s");
    }
    {
      h5::Id g = h5::open_group(file, "PartType0");
      m.gravity = h5::has_link(g, "Potential");
    }
    if (h5::is_group(file, "Parameters")) {
      h5::Id g = h5::open_group(file, "Parameters");
      for (const h5::AttrInfo& a : h5::list_attrs(g)) {
        bool ok = false;
        std::string lit = attr_literal(g, a, ok);
        if (ok) m.parameters.emplace_back(a.name, std::move(lit));
      }
    }
    {
      h5::Id g = h5::open_group(file, "Restart");
      for (const h5::AttrInfo& a : h5::list_attrs(g)) {
        if (a.count != 1) continue;
        if (a.name == "time") s.time = h5::read_attr_double(g, a.name);
        else if (a.name == "dt") s.dt = h5::read_attr_double(g, a.name);
        else if (a.name == "step") s.step = h5::read_attr_i64s(g, a.name)[0];
        else if (a.name == "run_id") s.run_id = h5::read_attr_string(g, a.name);
        else if (a.name == "StateChecksum" || a.name == "MetaChecksum") continue;
        else if (a.kind == h5::AttrKind::Float) s.clocks[a.name] = h5::read_attr_double(g, a.name);
        else if (a.kind == h5::AttrKind::Integer) s.counters[a.name] = h5::read_attr_i64s(g, a.name)[0];
      }
      for (const char* req : {"time", "dt", "step"})
        if (!h5::has_attr(g, req)) throw h5::Error(std::string("missing attribute Restart/") + req);
      std::size_t n = kAnyN;
      Rows rows = kAllRows;
      read_on_every_rank<h5::Error>(comm, [&] {  // (every rank reads alike up to here)
        if (comm.size() > 1 && h5::has_link(g, "pos")) {
          h5::Id d(h5::check_id(H5Dopen2(g, "pos", H5P_DEFAULT), "cannot open dataset Restart/pos"));
          const std::vector<hsize_t> dims = h5::dataset_shape(d);
          if (!dims.empty()) {
            n = static_cast<std::size_t>(dims[0]);
            rows = rank_rows(n, comm.rank(), comm.size());
          }
        }
        q.for_each_field([&](const FieldInfo& f, auto& a) {
          using T = typename std::decay_t<decltype(a)>::value_type;
          if (!f.has(kRestart)) return;
          if (!h5::has_link(g, f.name)) throw h5::Error(std::string("missing dataset Restart/") + f.name);
          if constexpr (std::is_same_v<T, Vec3>) read_vec(g, "Restart", f.name, n, a, rows);
          else read_col(g, "Restart", f.name, n, FileType<T>::mem(), a, rows);
        });
      });
      const bool sliced = keep_slices && rows != kAllRows;
      if (rows != kAllRows && !sliced)
        q.for_each_field([&](const FieldInfo& f, auto& a) {
          if (f.has(kRestart)) gather_slices(a, n, comm);
        });
      if (total) *total = sliced ? n : q.size();
      if (!h5::has_attr(g, "StateChecksum")) throw h5::Error("missing attribute Restart/StateChecksum");
      // (files written before the attribute existed carry none)
      if (h5::has_attr(g, "MetaChecksum") && h5::read_attr_string(g, "MetaChecksum") != meta_checksum_text(m))
        throw h5::Error("checksum mismatch in the run's parameters or Header (Parameters, Header, Units): the file "
                        "was edited or is corrupted");
      if (h5::read_attr_string(g, "StateChecksum") != state_checksum_text(s))
        throw h5::Error("checksum mismatch in the attributes of Restart (time, step, clocks): the file is corrupted");
      q.for_each_field([&](const FieldInfo& f, const auto& a) {
        if (!f.has(kRestart)) return;
        const char* name = f.name;
        if (!sliced) return verify_checksum(g, name, a);
        // (each rank its slice: the whole dataset's hash passed along the ranks)
        h5::Id d(h5::check_id(H5Dopen2(g, name, H5P_DEFAULT), std::string("cannot open Restart/") + name));
        const std::string want = h5::has_attr(d, "Checksum") ? h5::read_attr_string(d, "Checksum") : "";
        if (want.empty()) throw h5::Error(std::string("Restart/") + name + " has no Checksum attribute");
        if (want != chained_checksum_text(a, comm))
          throw h5::Error(std::string("checksum mismatch in Restart/") + name + ": the file is corrupted");
      });
    }
    q.resize(q.pos.size());  // (fields outside restart files: their initial values)
    p = std::move(q);
    meta = std::move(m);
    st = std::move(s);
  } catch (const h5::Error& e) {
    input_fail(path, e.what());
  }
}

}  // namespace emden
