// The registry of structures (src/accel/registry.h): every registered
// structure complete and consistent with its kernels, the knobs shared
// between structures declared alike, the front door's promises for every
// structure, and `canopy structures` printing what is registered.
#include <algorithm>
#include <cctype>
#include <regex>
#include <set>

#include "accel/structure.h"
#include "cli_support.h"
#include "gpu/embedded_shaders.h"
#include "scene/generators.h"
#include "test_support.h"
#include "trace/backend.h"

namespace canopy {
namespace {

bool has_kernel(const std::string& family, const std::string& name) {
    const std::vector<std::string> k = shaders::family_kernels(family);
    return std::find(k.begin(), k.end(), name) != k.end();
}

TEST(Registry, NamesAreUniqueAndParseInAnyCase) {
    ASSERT_FALSE(structures().empty());
    EXPECT_EQ(&default_structure(), structures().front());
    std::set<std::string> seen;
    for (const StructureType* t : structures()) {
        SCOPED_TRACE(t->name);
        EXPECT_TRUE(seen.insert(t->name).second) << "registered twice";
        ASSERT_FALSE(t->name.empty());
        // A word of lower-case letters and digits: an --accel spelling, a
        // test name, a JSON value and a kernel-name part alike.
        EXPECT_TRUE(std::all_of(t->name.begin(), t->name.end(),
                                [](unsigned char c) { return std::islower(c) || std::isdigit(c); }));
        EXPECT_NE(t->name, kEmbreeName);
        std::string upper = t->name;
        std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char c) { return std::toupper(c); });
        EXPECT_EQ(find_structure(upper), t);
        EXPECT_EQ(parse_backend(upper).structure, t);
        EXPECT_EQ(&structure_type(t->name), t);
    }
    EXPECT_TRUE(parse_backend("Embree").is_embree());
    EXPECT_EQ(find_structure("embree"), nullptr);
    try {
        parse_backend("bvh9");
        FAIL() << "no exception";
    } catch (const std::invalid_argument& e) {
        for (const StructureType* t : structures())  // the message names every choice
            EXPECT_NE(std::string(e.what()).find(t->name), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find(kEmbreeName), std::string::npos) << e.what();
    }
    const std::vector<Backend> all = backends();
    ASSERT_EQ(all.size(), structures().size() + 1);
    EXPECT_TRUE(all.back().is_embree());
}

TEST(Registry, EveryStructureIsCompleteAndHasItsKernels) {
    const std::regex colour("#[0-9a-f]{6}");
    for (const StructureType* t : structures()) {
        SCOPED_TRACE(t->name);
        EXPECT_FALSE(t->summary.empty());
        EXPECT_FALSE(t->work_unit.empty());
        EXPECT_TRUE(std::regex_match(t->colour, colour)) << t->colour;
        EXPECT_TRUE(t->build && t->stats && t->trace_cpu && t->overlay_levels && t->overlay_boxes);
        // The family's kernels, every variant the tracer may ask for.
        ASSERT_FALSE(t->family.empty());
        EXPECT_EQ(t->family.find('_'), std::string::npos) << "a family name is one word: " << t->family;
        for (const char* contracted : {"", "_contracted"})
            for (const char* by_address : {"", "_by_address"}) {
                const std::string base = "trace_" + t->family + contracted + by_address;
                EXPECT_TRUE(has_kernel(t->family, base)) << base;
                EXPECT_EQ(has_kernel(t->family, base + "_speculative"), t->traits.speculative_any_hit) << base;
            }
    }
}

TEST(Registry, SharedKnobsAreOneOptionWithOneDefault) {
    const std::vector<Knob> knobs = registered_knobs();
    std::set<std::string> names;
    for (const Knob& k : knobs) {
        EXPECT_TRUE(names.insert(k.name).second) << k.name;
        EXPECT_EQ(k.name.rfind("--", 0), 0u) << k.name;
        EXPECT_LE(k.min, k.value) << k.name;
        EXPECT_LE(k.value, k.max) << k.name;
        EXPECT_FALSE(k.help.empty()) << k.name;
    }
    const Params defaults;
    for (const StructureType* t : structures())
        for (const Knob& k : t->knobs) {
            const auto shared = std::find_if(knobs.begin(), knobs.end(), [&](const Knob& r) { return r.name == k.name; });
            ASSERT_NE(shared, knobs.end()) << k.name;
            EXPECT_EQ(shared->value, k.value) << t->name << " " << k.name;
            EXPECT_EQ(shared->min, k.min) << t->name << " " << k.name;
            EXPECT_EQ(shared->max, k.max) << t->name << " " << k.name;
            EXPECT_EQ(defaults.number(k.name), k.value) << k.name;
        }
    Params p;
    EXPECT_THROW(p.set("--no-such-knob", 1.0), std::invalid_argument);
    EXPECT_THROW(p.number("--no-such-knob"), std::logic_error);
    for (const Knob& k : knobs) {
        EXPECT_THROW(p.set(k.name, k.max + 1.0), std::invalid_argument) << k.name;
        EXPECT_NO_THROW(p.set(k.name, k.max + 1.0, false)) << k.name;  // the builder's wider range
        EXPECT_EQ(p.number(k.name), k.max + 1.0);
        if (k.integer) {
            EXPECT_THROW(p.set(k.name, k.min + 0.5), std::invalid_argument) << k.name;
        }
    }
}

// The front door, for every structure: zero-area triangles left out and
// counted, every other triangle in the kernels' triangle buffer under its
// own id, the statistics named and timed.
TEST(Registry, EveryStructureKeepsEveryTriangleItCanHit) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 400, 0.1f, 7, 0);
    const std::vector<uint32_t> zero_ids{3, 150, 399};
    for (uint32_t id : zero_ids) {  // collinear, then repeated vertices
        Triangle& t = soup.triangles[id];
        t.v[2] = id == 150 ? t.v[0] : t.v[0] + 2.0f * (t.v[1] - t.v[0]);
    }
    for (const StructureType* t : structures()) {
        SCOPED_TRACE(t->name);
        const Structure s = build_structure(soup, *t);
        EXPECT_EQ(s.type, t);
        EXPECT_EQ(s.stats.name, t->name);
        EXPECT_GT(s.stats.build_ms, 0.0);
        EXPECT_EQ(s.stats.zero_area, zero_ids.size());
        EXPECT_GE(s.stats.references, soup.size() - zero_ids.size());
        EXPECT_FALSE(s.gpu.data.empty());
        std::vector<int> seen(soup.size(), 0);
        for (const gl::GpuTriangle& g : s.gpu.triangles) {
            ASSERT_LT(g.id, soup.size());
            ++seen[g.id];
            const Triangle& in = soup.triangles[g.id];  // its own vertices under its own id
            EXPECT_EQ(to_glm(g.v0), in.v[0]);
            EXPECT_EQ(to_glm(g.v2), in.v[2]);
        }
        for (uint32_t id = 0; id < soup.size(); ++id) {
            const bool zero = std::find(zero_ids.begin(), zero_ids.end(), id) != zero_ids.end();
            EXPECT_EQ(seen[id] > 0, !zero) << "triangle " << id;
        }
        // Its overlay has boxes, at every level it claims.
        const int levels = t->overlay_levels(s);
        EXPECT_GE(levels, 1);
        EXPECT_EQ(levels > 1, t->traits.depth_slider);
        for (int level = 0; level < levels; ++level) EXPECT_FALSE(t->overlay_boxes(s, level, 100000, nullptr).empty());
    }
}

using cli_test::Cli;
using cli_test::Result;

TEST_F(Cli, StructuresListsTheRegistry) {
    const std::string json = path("structures.json");
    const Result r = run({"structures", "--json", json});
    ASSERT_EQ(r.code, 0) << r;
    const std::string text = cli_test::slurp(json);
    ASSERT_FALSE(text.empty());
    EXPECT_EQ(text.rfind("{\"structures\": [", 0), 0u) << text;
    EXPECT_EQ(std::count(text.begin(), text.end(), '{'), std::count(text.begin(), text.end(), '}'));
    EXPECT_EQ(std::count(text.begin(), text.end(), '['), std::count(text.begin(), text.end(), ']'));
    size_t last = 0;
    for (const StructureType* t : structures()) {  // in registration order
        const size_t at = text.find("{\"name\": \"" + t->name + "\", \"summary\": ");
        ASSERT_NE(at, std::string::npos) << t->name << "\n" << text;
        EXPECT_GT(at, last);
        last = at;
        const std::string entry = text.substr(at, text.find("]}", text.find("\"kernels\"", at)) - at);
        EXPECT_NE(entry.find("\"work_unit\": \"" + t->work_unit + "\""), std::string::npos) << entry;
        for (const Knob& k : t->knobs) EXPECT_NE(entry.find("{\"name\": \"" + k.name + "\", \"default\": "), std::string::npos) << entry;
        for (const std::string& k : shaders::family_kernels(t->family))
            EXPECT_NE(entry.find("\"" + k + "\""), std::string::npos) << k << ": " << entry;
        EXPECT_NE(r.out.find(t->name + ": " + t->summary), std::string::npos) << r;
    }
    EXPECT_NE(r.out.find(kEmbreeName), std::string::npos) << r;
}

}  // namespace
}  // namespace canopy
