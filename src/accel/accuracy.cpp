#include "accel/accuracy.h"

#include <stdexcept>

namespace canopy {

Accuracy Accuracy::fast() {
    Accuracy a;
    a.triangle = TriangleTest::MollerTrumbore;
    a.box = BoxTest::Plain;
    a.origin = OriginMethod::Epsilon;
    return a;
}

const char* triangle_test_name(TriangleTest t) {
    switch (t) {
        case TriangleTest::Watertight: return "watertight";
        case TriangleTest::Woop: return "woop";
        case TriangleTest::MollerTrumbore: break;
    }
    return "mt";
}
const char* box_test_name(BoxTest b) { return b == BoxTest::Robust ? "robust" : "plain"; }
const char* origin_method_name(OriginMethod o) { return o == OriginMethod::Offset ? "offset" : "epsilon"; }

std::string Accuracy::name() const {
    Accuracy f = fast();
    f.epsilon = epsilon;
    if (*this == f) return epsilon == Accuracy{}.epsilon ? "fast" : "fast epsilon=" + std::to_string(epsilon);
    Accuracy r = robust();
    r.epsilon = epsilon;
    if (*this == r) return "robust";
    std::string s = std::string("triangle=") + triangle_test_name(triangle) + " box=" + box_test_name(box) +
                    " origin=" + origin_method_name(origin);
    if (origin == OriginMethod::Epsilon && epsilon != Accuracy{}.epsilon) s += " epsilon=" + std::to_string(epsilon);
    return s;
}

Accuracy parse_accuracy(const std::string& preset, const std::string& triangle, const std::string& box,
                        const std::string& origin, float epsilon) {
    Accuracy a;
    if (preset == "fast") a = Accuracy::fast();
    else if (preset != "robust") throw std::invalid_argument("unknown accuracy preset '" + preset + "' (fast or robust)");
    if (triangle == "mt") a.triangle = TriangleTest::MollerTrumbore;
    else if (triangle == "watertight") a.triangle = TriangleTest::Watertight;
    else if (triangle == "woop") a.triangle = TriangleTest::Woop;
    else if (!triangle.empty())
        throw std::invalid_argument("unknown triangle test '" + triangle + "' (mt, watertight or woop)");
    if (box == "plain") a.box = BoxTest::Plain;
    else if (box == "robust") a.box = BoxTest::Robust;
    else if (!box.empty()) throw std::invalid_argument("unknown box test '" + box + "' (plain or robust)");
    if (origin == "epsilon") a.origin = OriginMethod::Epsilon;
    else if (origin == "offset") a.origin = OriginMethod::Offset;
    else if (!origin.empty()) throw std::invalid_argument("unknown ray origin method '" + origin + "' (epsilon or offset)");
    if (epsilon < 0.0f || !(epsilon < 1e30f)) throw std::invalid_argument("the epsilon must be positive and finite");
    if (epsilon > 0.0f) a.epsilon = epsilon;
    return a;
}

}  // namespace canopy
