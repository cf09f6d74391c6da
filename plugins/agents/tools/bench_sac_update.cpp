// Cost of one SAC update (batch 256 by default) on this machine, against the machine's limits:
//   rheo_agents_bench [obs_dim act_dim threads updates batch [bf16]]
// 1. The BLAS limit: sgemm GFLOP/s through the same libtorch -> BLAS path the update uses
//    (at::mm_out), for the update's own shapes, with 1 and `threads` BLAS threads.
// 2. libtorch's fixed cost per operation (dispatch, no arithmetic) and per autograd round trip.
// 3. The update itself: fills the replay buffer with random transitions, warms up, times
//    `updates` updates; wall and process CPU time, GFLOP/s and the fraction of the sgemm limit.
// 4. The REFERENCES.md §7 anchor (one autograd Adam step of a 19-256-256-1 MLP, batch 256) so
//    numbers from a loaded machine can be scaled.
#include "rheo_agents/job_pair.hpp"
#include "rheo_agents/sac.hpp"

#include <torch/torch.h>

#include <array>
#include <chrono>
#include <functional>
#include <cstdio>
#include <cstdlib>
#include <dlfcn.h>
#include <sys/resource.h>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

struct Timing {
  double wall_ms, cpu_ms;
};

// CPU time of the whole process (all threads, user + system), from getrusage.
double process_cpu_ms() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  auto ms = [](const timeval& t) { return 1e3 * double(t.tv_sec) + 1e-3 * double(t.tv_usec); };
  return ms(u.ru_utime) + ms(u.ru_stime);
}

template <class F>
Timing time_per_call(int reps, F&& f) {
  const double c0 = process_cpu_ms();
  const auto t0 = Clock::now();
  for (int i = 0; i < reps; ++i) f();
  const auto t1 = Clock::now();
  const double c1 = process_cpu_ms();
  return {std::chrono::duration<double, std::milli>(t1 - t0).count() / reps, (c1 - c0) / reps};
}

void set_blas_threads(int n) {
  using SetThreads = void (*)(int);
  if (auto* f = reinterpret_cast<SetThreads>(::dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(n);
}

const char* blas_core() {
  using Name = char* (*)();
  auto* f = reinterpret_cast<Name>(::dlsym(RTLD_DEFAULT, "openblas_get_corename"));
  return f ? f() : "(not OpenBLAS)";
}

// Floating-point operations of one update (multiply-adds of the GEMMs x 2; the elementwise work
// is negligible): actor forward on s and s' (2B rows), actor backward on s (weight gradients of
// every layer, input gradients of all but the first), the two target critics forward, the two
// critics forward + weight and hidden-input gradients, the two critics forward on (s, a_pi) +
// input gradients of every layer (down to the action).
double update_flops(const std::vector<std::int64_t>& actor, const std::vector<std::int64_t>& critic, double B) {
  auto pass = [&](const std::vector<std::int64_t>& s, bool skip_first) {
    double f = 0;
    for (std::size_t l = skip_first ? 1 : 0; l + 1 < s.size(); ++l) f += 2.0 * B * double(s[l] * s[l + 1]);
    return f;
  };
  const double actor_f = 2 * pass(actor, false) + pass(actor, false) + pass(actor, true);
  const double critics_f = 2 * (pass(critic, false) + pass(critic, false) + pass(critic, false) + pass(critic, true) +
                                pass(critic, false) + pass(critic, false));
  return actor_f + critics_f;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace rheo::agents;
  const int obs_dim = argc > 1 ? std::atoi(argv[1]) : 15;
  const int act_dim = argc > 2 ? std::atoi(argv[2]) : 4;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 1;
  const int updates = argc > 4 ? std::atoi(argv[4]) : 300;
  const int batch = argc > 5 ? std::atoi(argv[5]) : 256;
  const bool bf16 = argc > 6 && std::string(argv[6]) == "bf16";  // SacParams::bf16_hidden
  const std::int64_t H = 256, B = batch;

  // 1. sgemm through libtorch's BLAS (the update's shapes), 1 and `threads` threads.
  std::printf("BLAS: OpenBLAS core %s\n", blas_core());
  torch::set_num_threads(1);
  double sgemm_limit = 0;      // GFLOP/s of [B,H] x [H,H]^T with `threads` threads (wall)
  double sgemm_cpu_limit = 0;  // the same per second of process CPU time, 1 thread (steadier under load)
  for (int t : {1, threads}) {
    set_blas_threads(t);
    struct Shape {
      const char* what;
      std::int64_t m, k, n;
      bool trans_a, trans_b;
    };
    const Shape shapes[] = {{"forward  x W^T   [B,H]x[H,H]^T", B, H, H, false, true},
                            {"weights  g^T x   [B,H]^T x[B,H]", H, B, H, true, false},
                            {"inputs   g W     [B,H]x[H,H]", B, H, H, false, false},
                            {"actor s+s'       [2B,H]x[H,H]^T", 2 * B, H, H, false, true},
                            {"square 1024      [1024]^3", 1024, 1024, 1024, false, false}};
    for (const auto& s : shapes) {
      const auto a = s.trans_a ? torch::randn({s.k, s.m}).t() : torch::randn({s.m, s.k});
      const auto b = s.trans_b ? torch::randn({s.n, s.k}).t() : torch::randn({s.k, s.n});
      auto c = torch::empty({s.m, s.n});
      const int reps = s.m * s.k * s.n > 100000000 ? 20 : 300;
      for (int i = 0; i < 10; ++i) at::mm_out(c, a, b);
      const auto tm = time_per_call(reps, [&] { at::mm_out(c, a, b); });
      const double gflops = 2.0 * double(s.m * s.k * s.n) / (tm.wall_ms * 1e6);
      std::printf("sgemm %s, %d BLAS thread(s): %.3f ms wall (%.3f cpu), %.1f GFLOP/s\n", s.what, t, tm.wall_ms,
                  tm.cpu_ms, gflops);
      if (t == threads && &s == &shapes[0]) sgemm_limit = gflops;
      if (t == 1 && &s == &shapes[0]) sgemm_cpu_limit = 2.0 * double(s.m * s.k * s.n) / (tm.cpu_ms * 1e6);
    }
    if (t == threads && t == 1) break;
  }
  // The bfloat16 GEMM (oneDNN, on libtorch's OpenMP pool) that bf16_hidden uses.
  if (bf16_gemm_supported()) {
    set_blas_threads(1);
    for (int t : {1, threads}) {
      torch::set_num_threads(t);
      const auto a = torch::randn({B, H}).to(torch::kBFloat16), w = torch::randn({H, H}).to(torch::kBFloat16);
      auto c = torch::empty({B, H}, torch::kBFloat16);
      for (int i = 0; i < 10; ++i) at::mm_out(c, a, w.t());
      const auto tm = time_per_call(300, [&] { at::mm_out(c, a, w.t()); });
      std::printf("bf16 GEMM forward  x W^T   [B,H]x[H,H]^T, %d OpenMP thread(s): %.3f ms wall (%.3f cpu), %.1f GFLOP/s\n", t,
                  tm.wall_ms, tm.cpu_ms, 2.0 * double(B * H * H) / (tm.wall_ms * 1e6));
      if (t == threads) break;
    }
    torch::set_num_threads(1);
  }
  // The limit of the update's own scheme: two single-threaded GEMMs at once, one per thread
  // (JobPair, as the update's job pairs), float32 and bfloat16; GFLOP/s of both together.
  if (threads > 1) {
    set_blas_threads(1);
    torch::set_num_threads(1);
    JobPair pair;
    for (const bool half : {false, true}) {
      if (half && !bf16_gemm_supported()) break;
      const auto type = half ? torch::kBFloat16 : torch::kFloat32;
      std::array<torch::Tensor, 2> a, w, c;
      for (int k = 0; k < 2; ++k) {
        a[k] = torch::randn({B, H}).to(type);
        w[k] = torch::randn({H, H}).to(type);
        c[k] = torch::empty({B, H}, type);
      }
      const std::function<void(int)> job = [&](int k) { at::mm_out(c[k], a[k], w[k].t()); };
      for (int i = 0; i < 10; ++i) pair.run(job);
      const auto tm = time_per_call(300, [&] { pair.run(job); });
      std::printf("%s [B,H]x[H,H]^T twice at once, one per thread (the update's job pairs): %.3f ms wall (%.3f cpu), "
                  "%.1f GFLOP/s together\n",
                  half ? "bf16 GEMM" : "sgemm", tm.wall_ms, tm.cpu_ms, 4.0 * double(B * H * H) / (tm.wall_ms * 1e6));
    }
  }

  // 2. Per-operation cost of libtorch without arithmetic: a 4-element in-place add, a 4x4 mm into
  //    a preallocated output, and a tiny autograd forward + backward.
  {
    auto x = torch::zeros({4});
    const auto op = time_per_call(20000, [&] { x.add_(1.0); });
    const auto m = torch::randn({4, 4});
    auto out = torch::empty({4, 4});
    const auto mm = time_per_call(20000, [&] { at::mm_out(out, m, m); });
    auto w = torch::randn({4, 4}).requires_grad_(true);
    const auto ag = time_per_call(5000, [&] {
      const auto loss = torch::relu(at::mm(m, w)).sum();
      (void)torch::autograd::grad({loss}, {w});
    });
    std::printf("libtorch per op: add_ %.2f us, mm_out 4x4 %.2f us; autograd mm+relu+sum+grad %.1f us\n",
                op.wall_ms * 1e3, mm.wall_ms * 1e3, ag.wall_ms * 1e3);
  }

  // 3. The update.
  SacParams p;
  p.threads = threads;
  p.bf16_hidden = bf16;
  p.batch_size = batch;
  p.replay_size = 10000;
  p.warmup_steps = 1 << 30;  // no updates inside observe()
  rheo::Context ctx;
  Sac sac(p, ctx);
  rheo::TaskSpec spec;
  for (int i = 0; i < obs_dim; ++i) {
    spec.observation.low.push_back(-1);
    spec.observation.high.push_back(1);
  }
  for (int i = 0; i < act_dim; ++i) {
    spec.action.low.push_back(-1);
    spec.action.high.push_back(1);
  }
  sac.setup(spec);
  sac.reset(7);
  if (const char* t = std::getenv("RHEO_BENCH_TORCH_THREADS")) torch::set_num_threads(std::atoi(t));
  Rng rng(3);
  std::vector<double> o(obs_dim), n(obs_dim), a(act_dim);
  for (int t = 0; t < 5000; ++t) {
    for (auto& x : o) x = rng.uniform(-1, 1);
    for (auto& x : n) x = rng.uniform(-1, 1);
    for (auto& x : a) x = rng.uniform(-1, 1);
    rheo::Transition tr{o, a, rng.uniform(-1, 0), n, false, false, {}};
    sac.observe(tr);
  }
  for (int i = 0; i < 30; ++i) sac.update();
  const auto tu = time_per_call(updates, [&] { sac.update(); });
  std::vector<std::int64_t> actor_sizes{obs_dim, H, H, 2 * act_dim}, critic_sizes{obs_dim + act_dim, H, H, 1};
  const double gflop = update_flops(actor_sizes, critic_sizes, double(B)) / 1e9;
  const double rate = gflop / (tu.wall_ms * 1e-3), cpu_rate = gflop / (tu.cpu_ms * 1e-3);
  std::printf("sac update%s: obs %d act %d batch %d threads %d (torch %d): %.3f ms wall, %.3f ms cpu per update "
              "(%d updates); %.3f GFLOP -> %.1f GFLOP/s = %.2f of the %d-thread sgemm [B,H]x[H,H]^T (%.1f GFLOP/s)\n",
              bf16 ? " (bf16_hidden)" : "", obs_dim, act_dim, batch, threads, torch::get_num_threads(), tu.wall_ms, tu.cpu_ms, updates, gflop, rate,
              rate / sgemm_limit, threads, sgemm_limit);
  // On a loaded machine wall time includes waiting for a core; per CPU second both are steadier.
  std::printf("  per CPU second: update %.1f GFLOP/s, 1-thread sgemm %.1f GFLOP/s: fraction %.2f\n", cpu_rate,
              sgemm_cpu_limit, cpu_rate / sgemm_cpu_limit);

  // Where the time goes: the same updates again with the phase / kind profile attached.
  {
    SacProfile prof;
    sac.set_profile(&prof);
    const auto helper0 = sac.helper_jobs();
    const auto tp = time_per_call(updates, [&] { sac.update(); });
    sac.set_profile(nullptr);
    const double per = double(prof.updates);
    double phases = 0, kinds = 0;
    std::printf("profile (%lld updates, %.3f ms wall per update while profiled):\n", static_cast<long long>(prof.updates), tp.wall_ms);
    for (int i = 0; i < SacProfile::phases; ++i) {
      phases += prof.phase_ms[i];
      std::printf("  phase %-58s %7.3f ms wall\n", SacProfile::phase_names[i], prof.phase_ms[i] / per);
    }
    std::printf("  phases together %.3f ms wall\n", phases / per);
    for (int i = 0; i < SacProfile::kinds; ++i) {
      kinds += prof.kind_ms[i];
      std::printf("  work  %-58s %7.3f ms (all threads)\n", SacProfile::kind_names[i], prof.kind_ms[i] / per);
    }
    std::printf("  work together %.3f ms (all threads); the helper thread ran %.1f of the 10 jobs per update\n", kinds / per,
                double(sac.helper_jobs() - helper0) / per);
  }

  // 4. The REFERENCES.md §7 anchor, one BLAS thread as there.
  set_blas_threads(1);
  Mlp mlp({19, 256, 256, 1}, rng);
  Adam adam(mlp.parameters(), 1e-3);
  const auto x = torch::randn({256, 19});
  auto adam_step = [&] {
    const auto loss = mlp.forward(x).pow(2).mean();
    adam.step(torch::autograd::grad({loss}, mlp.parameters()));
  };
  for (int i = 0; i < 20; ++i) adam_step();
  const auto ta = time_per_call(updates, adam_step);
  std::printf("anchor (Adam step, 19-256-256-1, batch 256, 1 BLAS thread): %.3f ms wall, %.3f ms cpu; sac update / "
              "anchor = %.2f (cpu %.2f)\n",
              ta.wall_ms, ta.cpu_ms, tu.wall_ms / ta.wall_ms, tu.cpu_ms / ta.cpu_ms);
  return 0;
}
