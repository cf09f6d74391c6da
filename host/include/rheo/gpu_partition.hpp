// RHEO_GPU_PARTITION: how the CUDA plugins (lbm_cuda and the ibm coupler's split step) share the
// GPU's SMs while a coupler works beside the fluid's step. CUDA green contexts split the SMs into
// a group for the coupler's stream and the remainder for the fluid's outside half of the split
// step (lbm_cuda: RHEO_GPU_PARTITION_SCOPE), so that the coupler's small kernels no longer queue
// behind the fluid's resident blocks (docs/PERFORMANCE.md ## coupling: 37-47% -> 22-24% on the H100).
//   unset or empty  automatic: kAutoShare of the SMs for the coupler where green contexts work
//                   (40 of an H100's 132), no partition where they do not (old driver, other GPU)
//   0               no partition: every plugin keeps its own streams on the whole GPU
//   N > 0           a group of about N SMs; failures are errors
// Group sizes are rounded up to what cuDevSmResourceSplitByCount allows (compute capability 9.0:
// a multiple of 8, at least 8). Steps without a coupler never use the partition.
//
// Header-only and CUDA-only (include it from plugin sources built with the CUDA toolkit). Both
// plugins are shared libraries linked to the static CUDA runtime and must load on machines without
// a driver: nothing here links libcuda, the driver's entry points come from the runtime
// (cudaGetDriverEntryPointByVersion) the first time the partition is asked for. Each plugin makes
// the same split (same call, same arguments: group 0 is the coupler's, the remainder the fluid's),
// so two plugins with their own copies of this header get the same SMs per role.
//
// What the CUDA 13.0 driver API says (cuda.h, "Green Contexts"; cuEventRecord; cuLaunchKernel):
// - cuEventRecord: the event and the stream must be from the same context. Events recorded on a
//   green stream are made here in the stream's own context (create_event()); waiting on an event
//   of another context is allowed (cuStreamWaitEvent: "hEvent may be from a different context").
// - cuLaunchKernel: for context-less kernels (CUkernel, what the runtime launches since CUDA 12)
//   "the context to launch the kernel on will ... be taken from the specified stream", so <<<>>>
//   into a green stream runs in the green context's SMs with the primary context current.
// - cuCtxFromGreenCtx: the converted context "is a normal primary context but with the resources
//   of the specified green context": cudaMalloc'd memory of the primary context is usable there.
// tests/gpu_partition_probe.cu (lbm_cuda) checks all three on a device.
#pragma once

#include <rheo/errors.hpp>

#include <cuda.h>  // driver types only
#include <cudaTypedefs.h>
#include <cuda_runtime.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <string>

namespace rheo::gpu_partition {

enum class Role { Coupler = 0, Fluid = 1 };

inline const char* role_name(Role r) { return r == Role::Coupler ? "coupler" : "fluid"; }

// The coupler's share of the SMs when RHEO_GPU_PARTITION is unset (the best of 16..64 SMs of 132
// measured on the H100, docs/PERFORMANCE.md ## coupling, session 7 and 10).
inline constexpr double kAutoShare = 0.30;

// RHEO_GPU_PARTITION as a number: -1 unset or empty (automatic), 0 off, N > 0 the coupler's SM
// count. Throws rheo::Error for anything else.
inline int requested_sms() {
  const char* v = std::getenv("RHEO_GPU_PARTITION");
  if (!v || !*v) return -1;
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(v, &end, 10);
  if (errno != 0 || end == v || *end != '\0' || n < 0 || n > 100000)
    throw Error(std::string("RHEO_GPU_PARTITION=") + v +
                ": expected the coupler's SM count (e.g. 40), 0 for no partition, or unset for the automatic one");
  return int(n);
}

namespace detail {

// The driver entry points this header uses, fetched once per copy of the header.
struct Driver {
  PFN_cuGetErrorName_v6000 getErrorName = nullptr;
  PFN_cuDeviceGet_v2000 deviceGet = nullptr;
  PFN_cuDeviceGetDevResource_v12040 deviceGetDevResource = nullptr;
  PFN_cuDevSmResourceSplitByCount_v12040 smResourceSplitByCount = nullptr;
  PFN_cuDevResourceGenerateDesc_v12040 devResourceGenerateDesc = nullptr;
  PFN_cuGreenCtxCreate_v12040 greenCtxCreate = nullptr;
  PFN_cuGreenCtxGetDevResource_v12040 greenCtxGetDevResource = nullptr;
  PFN_cuCtxFromGreenCtx_v12040 ctxFromGreenCtx = nullptr;
  PFN_cuGreenCtxStreamCreate_v12050 greenCtxStreamCreate = nullptr;
  PFN_cuStreamGetCtx_v9020 streamGetCtx = nullptr;
  PFN_cuCtxPushCurrent_v4000 ctxPushCurrent = nullptr;
  PFN_cuCtxPopCurrent_v4000 ctxPopCurrent = nullptr;
  PFN_cuEventCreate_v2000 eventCreate = nullptr;
};

template <class Fn>
void load(Fn& fn, const char* symbol, unsigned version) {
  void* p = nullptr;
  cudaDriverEntryPointQueryResult status = cudaDriverEntryPointSymbolNotFound;
  const cudaError_t e = cudaGetDriverEntryPointByVersion(symbol, &p, version, cudaEnableDefault, &status);
  if (e != cudaSuccess)
    throw Error(std::string("RHEO_GPU_PARTITION: cudaGetDriverEntryPointByVersion(\"") + symbol + "\", " +
                std::to_string(version) + ") failed: " + cudaGetErrorName(e) + ": " + cudaGetErrorString(e));
  if (status != cudaDriverEntryPointSuccess || !p)
    throw Error(std::string("RHEO_GPU_PARTITION: the CUDA driver has no ") + symbol + " (version " + std::to_string(version) +
                (status == cudaDriverEntryPointVersionNotSufficent ? "; the driver is older than that" : "; symbol not found") +
                "): green contexts need a CUDA 12.5+ driver");
  fn = reinterpret_cast<Fn>(p);
}

inline const Driver& driver() {
  static std::mutex m;
  static Driver d;
  static bool loaded = false;
  std::lock_guard<std::mutex> lock(m);
  if (!loaded) {
    Driver n;
    load(n.getErrorName, "cuGetErrorName", 6000);
    load(n.deviceGet, "cuDeviceGet", 2000);
    load(n.deviceGetDevResource, "cuDeviceGetDevResource", 12040);
    load(n.smResourceSplitByCount, "cuDevSmResourceSplitByCount", 12040);
    load(n.devResourceGenerateDesc, "cuDevResourceGenerateDesc", 12040);
    load(n.greenCtxCreate, "cuGreenCtxCreate", 12040);
    load(n.greenCtxGetDevResource, "cuGreenCtxGetDevResource", 12040);
    load(n.ctxFromGreenCtx, "cuCtxFromGreenCtx", 12040);
    load(n.greenCtxStreamCreate, "cuGreenCtxStreamCreate", 12050);
    load(n.streamGetCtx, "cuStreamGetCtx", 9020);
    load(n.ctxPushCurrent, "cuCtxPushCurrent", 4000);
    load(n.ctxPopCurrent, "cuCtxPopCurrent", 4000);
    load(n.eventCreate, "cuEventCreate", 2000);
    d = n;
    loaded = true;
  }
  return d;
}

inline std::string result_name(CUresult r) {
  const char* name = nullptr;
  const Driver& d = driver();
  if (d.getErrorName && d.getErrorName(r, &name) == CUDA_SUCCESS && name) return name;
  return "CUresult " + std::to_string(int(r));
}

inline std::string setting(int sms) {
  return sms > 0 ? "RHEO_GPU_PARTITION=" + std::to_string(sms) : std::string("RHEO_GPU_PARTITION (automatic)");
}

// Throws rheo::Error naming the switch, the call and its CUresult.
inline void check(CUresult r, const char* call, int sms, const std::string& what = {}) {
  if (r == CUDA_SUCCESS) return;
  throw Error(setting(sms) + ": " + call + " failed: " + result_name(r) + (what.empty() ? std::string() : " (" + what + ")"));
}

inline void check_rt(cudaError_t e, const char* call, int sms) {
  if (e == cudaSuccess) return;
  throw Error(setting(sms) + ": " + call + " failed: " + cudaGetErrorName(e) + ": " + cudaGetErrorString(e));
}

}  // namespace detail

// One split of the current device: group 0 (>= the requested count) for the coupler, the
// remainder for the fluid. Green contexts are made per role when first asked for and kept for the
// process (never destroyed: streams of them may live until exit).
struct Partition {
  int requested = 0;            // RHEO_GPU_PARTITION
  int device = 0;               // runtime device ordinal
  unsigned device_sms = 0;      // SMs of the whole device
  unsigned min_partition = 0;   // sm.minSmPartitionSize
  unsigned alignment = 0;       // sm.smCoscheduledAlignment
  unsigned sms[2] = {0, 0};     // per Role: SMs of the group (coupler) and of the remainder (fluid)
  CUdevResource resource[2]{};  // per Role
  CUgreenCtx green[2] = {nullptr, nullptr};
  CUcontext context[2] = {nullptr, nullptr};  // cuCtxFromGreenCtx of green[]
  unsigned context_sms[2] = {0, 0};           // cuGreenCtxGetDevResource of green[]
};

// The partition for `sms` SMs on the current device (made on the first call for that count).
inline Partition& partition(int sms) {
  static std::mutex m;
  static auto* cache = new std::map<std::pair<int, int>, Partition>();  // never destroyed (see above)
  int device = 0;
  detail::check_rt(cudaGetDevice(&device), "cudaGetDevice", sms);
  std::lock_guard<std::mutex> lock(m);
  auto it = cache->find({device, sms});
  if (it != cache->end()) return it->second;
  const detail::Driver& d = detail::driver();
  detail::check_rt(cudaFree(nullptr), "cudaFree(nullptr) (primary context initialisation)", sms);
  Partition p;
  p.requested = sms;
  p.device = device;
  CUdevice dev = 0;
  detail::check(d.deviceGet(&dev, device), "cuDeviceGet", sms);
  CUdevResource all{};
  detail::check(d.deviceGetDevResource(dev, &all, CU_DEV_RESOURCE_TYPE_SM), "cuDeviceGetDevResource", sms);
  p.device_sms = all.sm.smCount;
  p.min_partition = all.sm.minSmPartitionSize;
  p.alignment = all.sm.smCoscheduledAlignment;
  if (unsigned(sms) >= p.device_sms)
    throw Error("RHEO_GPU_PARTITION=" + std::to_string(sms) + ": the device has only " + std::to_string(p.device_sms) +
                " SMs; the coupler's group must leave some to the fluid");
  unsigned groups = 1;
  CUdevResource group{}, rest{};
  detail::check(d.smResourceSplitByCount(&group, &groups, &all, &rest, 0, unsigned(sms)), "cuDevSmResourceSplitByCount", sms,
                "one group of at least " + std::to_string(sms) + " of " + std::to_string(p.device_sms) + " SMs");
  if (groups < 1 || group.sm.smCount == 0 || rest.sm.smCount == 0)
    throw Error("RHEO_GPU_PARTITION=" + std::to_string(sms) + ": cuDevSmResourceSplitByCount gave " + std::to_string(groups) +
                " group(s) of " + std::to_string(group.sm.smCount) + " SMs and a remainder of " + std::to_string(rest.sm.smCount) +
                " SMs (device: " + std::to_string(p.device_sms) + " SMs, minimum partition " + std::to_string(p.min_partition) +
                ", alignment " + std::to_string(p.alignment) + "): no split with SMs for both the coupler and the fluid");
  p.resource[int(Role::Coupler)] = group;
  p.resource[int(Role::Fluid)] = rest;
  p.sms[int(Role::Coupler)] = group.sm.smCount;
  p.sms[int(Role::Fluid)] = rest.sm.smCount;
  return cache->emplace(std::make_pair(device, sms), p).first->second;
}

// The green context of `role` in the partition for `sms` SMs (made on the first call).
inline CUcontext context(Role role, int sms) {
  Partition& p = partition(sms);
  static std::mutex m;
  std::lock_guard<std::mutex> lock(m);
  const int r = int(role);
  if (!p.context[r]) {
    const detail::Driver& d = detail::driver();
    CUdevice dev = 0;
    detail::check(d.deviceGet(&dev, p.device), "cuDeviceGet", sms);
    CUdevResourceDesc desc = nullptr;
    detail::check(d.devResourceGenerateDesc(&desc, &p.resource[r], 1), "cuDevResourceGenerateDesc", sms, role_name(role));
    CUgreenCtx green = nullptr;
    detail::check(d.greenCtxCreate(&green, desc, dev, CU_GREEN_CTX_DEFAULT_STREAM), "cuGreenCtxCreate", sms,
                  std::string("the ") + role_name(role) + "'s " + std::to_string(p.sms[r]) + " SMs");
    CUdevResource got{};
    detail::check(d.greenCtxGetDevResource(green, &got, CU_DEV_RESOURCE_TYPE_SM), "cuGreenCtxGetDevResource", sms,
                  role_name(role));
    CUcontext ctx = nullptr;
    detail::check(d.ctxFromGreenCtx(&ctx, green), "cuCtxFromGreenCtx", sms, role_name(role));
    p.green[r] = green;
    p.context[r] = ctx;
    p.context_sms[r] = got.sm.smCount;
    std::printf("%s: %s green context on %u SMs (coupler group %u, fluid remainder %u, device %u SMs; "
                "minimum partition %u, alignment %u)\n",
                detail::setting(requested_sms() > 0 ? sms : -1).c_str(), role_name(role), got.sm.smCount, p.sms[0], p.sms[1],
                p.device_sms, p.min_partition, p.alignment);
    std::fflush(stdout);
  }
  return p.context[r];
}

// The coupler's SM count on the current device: RHEO_GPU_PARTITION's N, or (unset) kAutoShare of
// the SMs rounded up to the driver's alignment and minimum; 0 with RHEO_GPU_PARTITION=0.
inline int coupler_sms() {
  const int requested = requested_sms();
  if (requested >= 0) return requested;
  int device = 0;
  detail::check_rt(cudaGetDevice(&device), "cudaGetDevice", -1);
  detail::check_rt(cudaFree(nullptr), "cudaFree(nullptr) (primary context initialisation)", -1);
  const detail::Driver& d = detail::driver();
  CUdevice dev = 0;
  detail::check(d.deviceGet(&dev, device), "cuDeviceGet", -1);
  CUdevResource all{};
  detail::check(d.deviceGetDevResource(dev, &all, CU_DEV_RESOURCE_TYPE_SM), "cuDeviceGetDevResource", -1);
  const unsigned align = std::max(1u, all.sm.smCoscheduledAlignment);
  const unsigned wanted = unsigned(std::ceil(kAutoShare * double(all.sm.smCount)));
  return int(std::max(all.sm.minSmPartitionSize, (wanted + align - 1) / align * align));
}

// Whether the coupler and the fluid's outside half run on a partition: RHEO_GPU_PARTITION=N
// always (its failures are errors), unset where both green contexts can be made (tried once per
// process; any failure turns it off), 0 never.
inline bool enabled() {
  const int requested = requested_sms();
  if (requested != -1) return requested > 0;
  static std::mutex m;
  static int automatic = -1;  // -1 not tried, 0 unavailable, 1 made
  std::lock_guard<std::mutex> lock(m);
  if (automatic < 0) {
    try {
      const int sms = coupler_sms();
      context(Role::Coupler, sms);
      context(Role::Fluid, sms);
      automatic = 1;
    } catch (const Error&) {
      automatic = 0;  // an old driver, a GPU without green contexts, too few SMs: the whole GPU for both
    }
  }
  return automatic == 1;
}

// A stream of `role`'s green context (non-blocking, the given priority; lower numbers are higher
// priorities, clamped to the device's range). Only where enabled().
inline cudaStream_t stream(Role role, int priority) {
  if (!enabled())
    throw Error("rheo::gpu_partition::stream(): no GPU partition (RHEO_GPU_PARTITION=0, or green contexts unavailable)");
  const int sms = coupler_sms();
  context(role, sms);
  const Partition& p = partition(sms);
  CUstream s = nullptr;
  detail::check(detail::driver().greenCtxStreamCreate(&s, p.green[int(role)], CU_STREAM_NON_BLOCKING, priority),
                "cuGreenCtxStreamCreate", sms, std::string("the ") + role_name(role) + "'s stream");
  return reinterpret_cast<cudaStream_t>(s);
}

// Makes the context `stream` belongs to current on this thread for its lifetime (a green
// context's for a green stream); restores the previous one after. For runtime calls that act in
// the current context (cudaEventCreate) on behalf of a green stream.
class StreamContext {
 public:
  explicit StreamContext(cudaStream_t stream) {
    const detail::Driver& d = detail::driver();
    CUcontext ctx = nullptr;
    detail::check(d.streamGetCtx(reinterpret_cast<CUstream>(stream), &ctx), "cuStreamGetCtx", -1);
    detail::check(d.ctxPushCurrent(ctx), "cuCtxPushCurrent", -1);
  }
  ~StreamContext() {
    CUcontext popped = nullptr;
    detail::driver().ctxPopCurrent(&popped);  // cannot fail after a successful push; nothing to report to in a destructor
  }
  StreamContext(const StreamContext&) = delete;
  StreamContext& operator=(const StreamContext&) = delete;
};

// An event of the context `stream` belongs to, to be recorded on `stream` (cuEventRecord wants the
// event and the stream in the same context). flags: cudaEventDefault, cudaEventDisableTiming (the
// same bits as CU_EVENT_*). Destroy it with cudaEventDestroy.
inline cudaEvent_t create_event(cudaStream_t stream, unsigned flags) {
  const StreamContext scope(stream);
  CUevent e = nullptr;
  detail::check(detail::driver().eventCreate(&e, flags), "cuEventCreate", -1, "an event in the stream's context");
  return reinterpret_cast<cudaEvent_t>(e);
}

}  // namespace rheo::gpu_partition
