#include "trace/embree_tracer.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace canopy {
namespace {

// Embree's precondition on a ray (RayK::valid in its sources, an assertion in
// Debian's build): origin and direction components of magnitude at most
// 1.844e18, tnear and tfar not NaN. Rays outside it are answered as misses
// here, which is what our own tracers answer for them, instead of aborting.
bool embree_accepts(const Ray& r) {
    constexpr float kLarge = 1.844e18f;
    const float c[6] = {r.origin.x, r.origin.y, r.origin.z, r.dir.x, r.dir.y, r.dir.z};
    for (float v : c)
        if (!(std::fabs(v) <= kLarge)) return false;
    return !std::isnan(r.tmin) && !std::isnan(r.tmax);
}

RTCRay to_embree(const Ray& r) {
    RTCRay ray{};
    ray.org_x = r.origin.x; ray.org_y = r.origin.y; ray.org_z = r.origin.z;
    ray.dir_x = r.dir.x; ray.dir_y = r.dir.y; ray.dir_z = r.dir.z;
    ray.tnear = r.tmin;
    ray.tfar = r.tmax;
    ray.mask = 0xFFFFFFFFu;
    return ray;
}

}  // namespace

EmbreeTracer::EmbreeTracer(const TriangleSoup& soup, RTCBuildQuality quality, bool robust) {
    device_ = rtcNewDevice(nullptr);
    if (!device_) throw std::runtime_error("rtcNewDevice failed (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
    scene_ = rtcNewScene(device_);
    rtcSetSceneBuildQuality(scene_, quality);
    rtcSetSceneFlags(scene_, robust ? RTC_SCENE_FLAG_ROBUST : RTC_SCENE_FLAG_NONE);
    RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(geom, quality);
    const size_t n = soup.size();
    // Unshared vertices: triangle i uses vertices 3i, 3i+1, 3i+2, so Embree sees
    // exactly our world-space floats and its primID is our triangle id.
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                          3 * sizeof(float), 3 * n));
    auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                               3 * sizeof(uint32_t), n));
    if (n > 0 && (!v || !idx)) throw std::runtime_error("Embree could not allocate geometry buffers");
    for (size_t i = 0; i < n; ++i) {
        for (int k = 0; k < 3; ++k) {
            const glm::vec3& p = soup.triangles[i].v[k];
            v[9 * i + 3 * k + 0] = p.x;
            v[9 * i + 3 * k + 1] = p.y;
            v[9 * i + 3 * k + 2] = p.z;
            idx[3 * i + k] = static_cast<uint32_t>(3 * i + k);
        }
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene_, geom);
    rtcReleaseGeometry(geom);
    const auto start = std::chrono::steady_clock::now();  // the build alone, as our builders are timed
    rtcCommitScene(scene_);
    build_ms_ = ms_since(start);
    if (rtcGetDeviceError(device_) != RTC_ERROR_NONE) throw std::runtime_error("Embree failed to build the scene");
}

EmbreeTracer::~EmbreeTracer() {
    if (scene_) rtcReleaseScene(scene_);
    if (device_) rtcReleaseDevice(device_);
}

std::vector<Hit> EmbreeTracer::trace(std::span<const Ray> rays, Query query) {
    std::vector<Hit> hits(rays.size());
    const auto start = std::chrono::steady_clock::now();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 256), [&](const tbb::blocked_range<size_t>& range) {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        for (size_t i = range.begin(); i != range.end(); ++i) {
            const Ray& r = rays[i];
            if (!embree_accepts(r)) {
                hits[i] = miss();
                continue;
            }
            if (query == Query::Any) {
                RTCRay ray = to_embree(r);
                rtcOccluded1(scene_, &context, &ray);
                // Embree marks an occluded ray by setting tfar to -inf.
                hits[i] = ray.tfar == -std::numeric_limits<float>::infinity() ? Hit{r.tmin, 0u, 0.0f, 0.0f} : miss();
                continue;
            }
            RTCRayHit rh{};
            rh.ray = to_embree(r);
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(scene_, &context, &rh);
            hits[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? miss()
                                                                 : Hit{rh.ray.tfar, rh.hit.primID, rh.hit.u, rh.hit.v};
        }
    });
    trace_ms_ = ms_since(start);
    return hits;
}

std::vector<Hit> EmbreeTracer::trace_packets(std::span<const Ray> rays, Query query) {
    std::vector<Hit> hits(rays.size());
    const size_t packets = (rays.size() + 7) / 8;
    const auto start = std::chrono::steady_clock::now();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, packets, 32), [&](const tbb::blocked_range<size_t>& range) {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        for (size_t p = range.begin(); p != range.end(); ++p) {
            alignas(32) int valid[8];
            alignas(32) RTCRayHit8 rh;
            for (int k = 0; k < 8; ++k) {
                const size_t i = p * 8 + size_t(k);
                const bool ok = i < rays.size() && embree_accepts(rays[i]);
                valid[k] = ok ? -1 : 0;
                const Ray& r = rays[std::min(i, rays.size() - 1)];
                rh.ray.org_x[k] = r.origin.x; rh.ray.org_y[k] = r.origin.y; rh.ray.org_z[k] = r.origin.z;
                rh.ray.dir_x[k] = r.dir.x; rh.ray.dir_y[k] = r.dir.y; rh.ray.dir_z[k] = r.dir.z;
                rh.ray.tnear[k] = r.tmin;
                rh.ray.tfar[k] = r.tmax;
                rh.ray.mask[k] = 0xFFFFFFFFu;
                rh.ray.time[k] = 0.0f;
                rh.ray.flags[k] = 0;
                rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
                rh.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
            }
            if (query == Query::Any) rtcOccluded8(valid, scene_, &context, &rh.ray);
            else rtcIntersect8(valid, scene_, &context, &rh);
            for (int k = 0; k < 8; ++k) {
                const size_t i = p * 8 + size_t(k);
                if (i >= rays.size()) break;
                if (!valid[k]) hits[i] = miss();
                else if (query == Query::Any)
                    hits[i] = rh.ray.tfar[k] == -std::numeric_limits<float>::infinity() ? Hit{rays[i].tmin, 0u, 0.0f, 0.0f}
                                                                                        : miss();
                else
                    hits[i] = rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID
                                  ? miss()
                                  : Hit{rh.ray.tfar[k], rh.hit.primID[k], rh.hit.u[k], rh.hit.v[k]};
            }
        }
    });
    trace_ms_ = ms_since(start);
    return hits;
}

}  // namespace canopy
