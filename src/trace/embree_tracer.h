// Embree 3 (rtcIntersect1, or rtcOccluded1 for Query::Any, on one triangle
// geometry whose primIDs are our triangle ids), on all cores via TBB: the
// reference every structure is held to.
#pragma once

#include <embree3/rtcore.h>

#include "scene/triangle_soup.h"
#include "trace/tracer.h"

namespace canopy {

class EmbreeTracer : public Tracer {
public:
    // `robust`: RTC_SCENE_FLAG_ROBUST (watertight, as our kernels; the default
    // here), else Embree's default, faster mode.
    explicit EmbreeTracer(const TriangleSoup& soup, RTCBuildQuality quality = RTC_BUILD_QUALITY_MEDIUM,
                          bool robust = true);
    ~EmbreeTracer() override;
    EmbreeTracer(const EmbreeTracer&) = delete;
    EmbreeTracer& operator=(const EmbreeTracer&) = delete;

    std::string name() const override { return "embree"; }
    // Query::Any: rtcOccluded1, which says only whether something was hit; an
    // occluded ray's record is {t = tmin, triangle = 0, u = v = 0}.
    std::vector<Hit> trace(std::span<const Ray> rays, Query query = Query::Closest) override;
    // The same through rtcIntersect8 / rtcOccluded8, packets of 8 consecutive
    // rays: Embree's packet upper bound for coherent rays (trace_ms() after).
    std::vector<Hit> trace_packets(std::span<const Ray> rays, Query query = Query::Closest);

private:
    RTCDevice device_ = nullptr;
    RTCScene scene_ = nullptr;
};

}  // namespace canopy
