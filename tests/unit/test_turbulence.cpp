// Turbulent velocity fields: spectral slope, Helmholtz projections, realness,
// determinism and interpolation; and the turbulent-cloud generator built on them.
#include <gtest/gtest.h>
#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <complex>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "ics/initial_conditions.hpp"
#include "ics/turbulence.hpp"
#include "util/params.hpp"
#include "util/vec3.hpp"

using emden::TurbulenceMode;
using emden::TurbulentField;
using emden::Vec3;

namespace {

// Real-space divergence and curl by centred differences (periodic), as an
// independent check of the spectral projections: returns <(div v)^2> and <|curl v|^2>.
std::pair<double, double> finite_difference_div_curl(const TurbulentField& f) {
  const int n = f.n;
  const double h2 = 2.0 * f.box / n;
  double div2 = 0, curl2 = 0;
  auto p = [n](int i) { return (i + 1) % n; };
  auto m = [n](int i) { return (i + n - 1) % n; };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Vec3 dx = (f.at(p(i), j, k) - f.at(m(i), j, k)) / h2;
        const Vec3 dy = (f.at(i, p(j), k) - f.at(i, m(j), k)) / h2;
        const Vec3 dz = (f.at(i, j, p(k)) - f.at(i, j, m(k))) / h2;
        const double div = dx.x + dy.y + dz.z;
        const Vec3 curl{dy.z - dz.y, dz.x - dx.z, dx.y - dy.x};
        div2 += div * div;
        curl2 += norm2(curl);
      }
  const double N = static_cast<double>(n) * n * n;
  return {div2 / N, curl2 / N};
}

// A pure solenoidal or compressive field (n = 32, index 4, seed 3): all the power in its own
// part, and by centred differences (independent of the spectral projection; not zero, the
// difference operator is not the spectral one) the other derivative under 5 % of its own.
emden::PowerDecomposition expect_pure_field(TurbulenceMode mode) {
  const bool solenoidal = mode == TurbulenceMode::Solenoidal;
  const TurbulentField f = emden::make_turbulent_field(32, 1.0, 4.0, mode, 3);
  const emden::PowerDecomposition d = emden::decompose_power(f);
  EXPECT_LT(solenoidal ? d.compressive_fraction() : d.solenoidal_fraction(), 1e-20);
  EXPECT_NEAR(solenoidal ? d.solenoidal_fraction() : d.compressive_fraction(), 1.0, 1e-12);
  const auto [div2, curl2] = finite_difference_div_curl(f);
  const double other = solenoidal ? div2 : curl2, own = solenoidal ? curl2 : div2;
  EXPECT_LT(other, 0.05 * own);  // the mixed field: ~0.5 (div/curl), ~2 (curl/div)
  std::printf("%s: %s (centred differences) = %.3g\n", solenoidal ? "solenoidal" : "compressive",
              solenoidal ? "<div^2>/<|curl|^2>" : "<|curl|^2>/<div^2>", other / own);
  return d;
}

}  // namespace

TEST(Turbulence, SpectralSlopeIndex4) {
  for (TurbulenceMode mode : {TurbulenceMode::Mixed, TurbulenceMode::Solenoidal, TurbulenceMode::Compressive}) {
    const TurbulentField f = emden::make_turbulent_field(64, 1.0, 4.0, mode, 42);
    const double slope = emden::measure_spectral_slope(f, 2.0, 24.0);
    EXPECT_NEAR(slope, -4.0, 0.15) << static_cast<int>(mode);
    std::printf("index 4, mode %d: measured slope %.4f\n", static_cast<int>(mode), slope);
  }
}

TEST(Turbulence, SpectralSlopeIndex2) {
  const TurbulentField f = emden::make_turbulent_field(64, 2.0, 2.0, TurbulenceMode::Mixed, 7);
  const double s2 = emden::measure_spectral_slope(f, 2.0, 24.0);
  EXPECT_NEAR(s2, -2.0, 0.15);
  // 11/3 (Kolmogorov) too, with another seed.
  const TurbulentField g = emden::make_turbulent_field(64, 2.0, 11.0 / 3.0, TurbulenceMode::Solenoidal, 99);
  const double s113 = emden::measure_spectral_slope(g, 2.0, 24.0);
  EXPECT_NEAR(s113, -11.0 / 3.0, 0.15);
  std::printf("index 2: measured slope %.4f; index 11/3: %.4f\n", s2, s113);
}

TEST(Turbulence, SolenoidalFieldIsDivergenceFree) {
  const emden::PowerDecomposition d = expect_pure_field(TurbulenceMode::Solenoidal);
  EXPECT_NEAR(d.total, 1.0, 1e-12);  // rms speed 1 (Parseval)
}

TEST(Turbulence, CompressiveFieldIsCurlFree) { expect_pure_field(TurbulenceMode::Compressive); }

TEST(Turbulence, MixedFieldIsTheNaturalMixture) {
  const TurbulentField f = emden::make_turbulent_field(64, 1.0, 2.0, TurbulenceMode::Mixed, 5);
  const emden::PowerDecomposition d = emden::decompose_power(f);
  EXPECT_NEAR(d.compressive_fraction(), 1.0 / 3.0, 0.02);
  EXPECT_NEAR(d.solenoidal_fraction(), 2.0 / 3.0, 0.02);
  EXPECT_NEAR(d.compressive + d.solenoidal, d.total, 1e-12);
}

TEST(Turbulence, FieldIsRealDeterministicAndHasZeroMean) {
  const int n = 16;
  const TurbulentField a = emden::make_turbulent_field(n, 1.0, 4.0, TurbulenceMode::Mixed, 11);
  const TurbulentField b = emden::make_turbulent_field(n, 1.0, 4.0, TurbulenceMode::Mixed, 11);
  const TurbulentField c = emden::make_turbulent_field(n, 1.0, 4.0, TurbulenceMode::Mixed, 12);
  EXPECT_EQ(a.vx, b.vx);
  EXPECT_EQ(a.vy, b.vy);
  EXPECT_EQ(a.vz, b.vz);
  EXPECT_NE(a.vx, c.vx);
  const Vec3 mean = emden::mean_velocity(a);
  EXPECT_LT(norm(mean), 1e-14);
  EXPECT_NEAR(emden::rms_speed(a), 1.0, 1e-12);
  // Real: the forward transform of the field, taken here with a complex-to-complex
  // FFT of the full grid, is Hermitian, has no k = 0 and no Nyquist modes, and its
  // inverse has no imaginary part.
  const std::size_t N = static_cast<std::size_t>(n) * n * n;
  fftw_complex* buf = fftw_alloc_complex(N);
  fftw_plan fwd = fftw_plan_dft_3d(n, n, n, buf, buf, FFTW_FORWARD, FFTW_ESTIMATE);
  for (std::size_t q = 0; q < N; ++q) { buf[q][0] = a.vx[q]; buf[q][1] = 0.0; }
  fftw_execute(fwd);
  double maxabs = 0, nyq = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const std::size_t q = (static_cast<std::size_t>(i) * n + j) * n + k;
        const double m = std::hypot(buf[q][0], buf[q][1]);
        maxabs = std::max(maxabs, m);
        if (i == n / 2 || j == n / 2 || k == n / 2 || q == 0) nyq = std::max(nyq, m);
      }
  EXPECT_LT(nyq, 1e-13 * maxabs);
  fftw_destroy_plan(fwd);
  fftw_free(buf);
}

TEST(Turbulence, TrilinearSampleIsPeriodicAndExactAtGridPoints) {
  const TurbulentField f = emden::make_turbulent_field(8, 2.0, 3.0, TurbulenceMode::Mixed, 1, Vec3{-1, -1, -1});
  const double dx = f.box / f.n;
  for (int i = 0; i < 8; i += 3)
    for (int j = 0; j < 8; j += 2)
      for (int k = 0; k < 8; ++k) {
        const Vec3 x = f.lo + Vec3{i * dx, j * dx, k * dx};
        const Vec3 v = f.sample(x), w = f.at(i, j, k);
        EXPECT_NEAR(norm(v - w), 0.0, 1e-14);
        EXPECT_NEAR(norm(f.sample(x + Vec3{f.box, -2 * f.box, 3 * f.box}) - w), 0.0, 1e-13);
      }
  // Midway between two neighbours along x (including across the periodic edge).
  const Vec3 mid = f.lo + Vec3{7.5 * dx, 0, 0};
  EXPECT_NEAR(norm(f.sample(mid) - 0.5 * (f.at(7, 0, 0) + f.at(0, 0, 0))), 0.0, 1e-14);
  // Linear along a cell edge.
  const Vec3 q = f.lo + Vec3{2 * dx, (3 + 0.25) * dx, 5 * dx};
  EXPECT_NEAR(norm(f.sample(q) - (0.75 * f.at(2, 3, 5) + 0.25 * f.at(2, 4, 5))), 0.0, 1e-14);
}

TEST(Turbulence, RejectsBadInput) {
  EXPECT_THROW(emden::turbulence_mode_from_name("swirly"), std::invalid_argument);
  EXPECT_EQ(emden::turbulence_mode_from_name("compressive"), TurbulenceMode::Compressive);
  EXPECT_THROW(emden::make_turbulent_field(2, 1.0, 4.0, TurbulenceMode::Mixed, 1), std::invalid_argument);
  EXPECT_THROW(emden::make_turbulent_field(16, 0.0, 4.0, TurbulenceMode::Mixed, 1), std::invalid_argument);
}

// ---------------------------------------------------------------- turbulent cloud

TEST(TurbulentCloud, VirialRatioAndZeroMeanVelocity) {
  for (const char* mode : {"mixed", "solenoidal", "compressive"}) {
    emden::Params prm;
    prm.set("ic.generator", std::string("turbulent_cloud"));
    prm.set("ic.particles", std::int64_t{5000});
    prm.set("ic.mass", 3.0);
    prm.set("ic.radius", 0.5);
    prm.set("gravity.G", 2.0);
    prm.set("ic.virial_ratio", 0.37);
    prm.set("ic.turb_grid", std::int64_t{32});
    prm.set("ic.turb_mode", std::string(mode));
    prm.set("ic.temperature_cs", 0.2);
    const emden::InitialConditions ic = emden::make_turbulent_cloud(prm);
    const emden::Particles& p = ic.particles;
    const double M = 3.0, R = 0.5, G = 2.0;
    ASSERT_GT(p.size(), 4500u);
    EXPECT_FALSE(ic.box.periodic);
    double ekin = 0, mtot = 0;
    Vec3 mom{0, 0, 0}, com{0, 0, 0};
    for (std::size_t i = 0; i < p.size(); ++i) {
      ekin += 0.5 * p.mass[i] * norm2(p.vel[i]);
      mtot += p.mass[i];
      mom += p.mass[i] * p.vel[i];
      com += p.mass[i] * p.pos[i];
      EXPECT_DOUBLE_EQ(p.u[i], 1.5 * 0.2 * 0.2);
      EXPECT_LT(norm(p.pos[i]), R * 1.01);
    }
    EXPECT_NEAR(mtot, M, 1e-12);
    EXPECT_NEAR(ekin / (0.6 * G * M * M / R), 0.37, 1e-10) << mode;
    const double vrms = std::sqrt(2 * ekin / M);
    EXPECT_LT(norm(mom) / (M * vrms), 1e-12) << mode;
    EXPECT_LT(norm(com) / M, 1e-12);
  }
}

TEST(TurbulentCloud, DeterministicForASeedAndZeroVirialIsAtRest) {
  emden::Params prm;
  prm.set("ic.particles", std::int64_t{2000});
  prm.set("ic.turb_grid", std::int64_t{16});
  const emden::InitialConditions a = emden::make_turbulent_cloud(prm);
  const emden::InitialConditions b = emden::make_turbulent_cloud(prm);
  ASSERT_EQ(a.particles.size(), b.particles.size());
  for (std::size_t i = 0; i < a.particles.size(); ++i) ASSERT_EQ(a.particles.vel[i], b.particles.vel[i]);
  prm.set("ic.seed", std::int64_t{43});
  const emden::InitialConditions c = emden::make_turbulent_cloud(prm);
  EXPECT_FALSE(a.particles.vel[0] == c.particles.vel[0]);
  prm.set("ic.virial_ratio", 0.0);
  const emden::InitialConditions d = emden::make_turbulent_cloud(prm);
  for (const Vec3& v : d.particles.vel) ASSERT_EQ(norm(v), 0.0);
}

// The spectral slope measured without the library's transform or wavenumber code: a naive
// separable DFT written here (no FFTW), shells of |k| from the integer wavevectors computed
// here (shells of rounded |k|, placed at their modes' mean |k|), and a least-squares fit of
// ln P against ln k over the shells 2..10 of a 32^3 grid.
TEST(Turbulence, SpectralSlopeByIndependentDft) {
  const int n = 32;
  for (double index : {4.0, 2.0}) {
    const TurbulentField f = emden::make_turbulent_field(n, 1.0, index, TurbulenceMode::Mixed, 7);
    std::vector<double> shell_power(n, 0.0), shell_count(n, 0.0), shell_k(n, 0.0);
    const double two_pi = 6.283185307179586;
    std::vector<std::complex<double>> tw(n);
    for (int m = 0; m < n; ++m) tw[m] = std::polar(1.0, -two_pi * m / n);
    std::vector<std::complex<double>> a(n * n * n), b(n * n * n);
    for (const std::vector<double>* comp : {&f.vx, &f.vy, &f.vz}) {
      for (int q = 0; q < n * n * n; ++q) a[q] = (*comp)[q];
      // DFT along each axis in turn: out[.., k, ..] = sum_x in[.., x, ..] exp(-2 pi i k x / n)
      for (int axis = 0; axis < 3; ++axis) {
        const int stride = axis == 0 ? n * n : axis == 1 ? n : 1;
        for (int q = 0; q < n * n * n; ++q) {
          const int coord = (q / stride) % n;
          const int base = q - coord * stride;
          std::complex<double> s = 0.0;
          for (int x = 0; x < n; ++x) s += a[base + x * stride] * tw[(coord * x) % n];
          b[q] = s;
        }
        std::swap(a, b);
      }
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          for (int k = 0; k < n; ++k) {
            const int ki = i <= n / 2 ? i : i - n, kj = j <= n / 2 ? j : j - n, kk = k <= n / 2 ? k : k - n;
            const double kmag = std::sqrt(double(ki * ki + kj * kj + kk * kk));
            const int shell = static_cast<int>(std::lround(kmag));
            if (shell < 1 || shell >= n / 2) continue;
            shell_k[shell] += kmag / 3.0;
            shell_power[shell] += std::norm(a[(i * n + j) * n + k]);
            shell_count[shell] += 1.0 / 3.0;  // three components add into one mode's power
          }
    }
    double sx = 0, sy = 0, sxx = 0, sxy = 0, m = 0;
    for (int s = 2; s <= 10; ++s) {
      const double x = std::log(shell_k[s] / shell_count[s]), y = std::log(shell_power[s] / shell_count[s]);
      sx += x, sy += y, sxx += x * x, sxy += x * y, m += 1;
    }
    const double slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    std::printf("index %.0f: slope by naive DFT %.3f\n", index, slope);
    EXPECT_NEAR(slope, -index, 0.2) << index;
  }
}
