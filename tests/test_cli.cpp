// End-to-end tests of the `canopy` program: runs the built binary (CANOPY_BINARY)
// as a child process and checks its exit code, its output and the files it
// writes. The environment is passed through, so under ctest every GPU run has
// CANOPY_VALIDATION=1 and any validation message fails it with exit code 4.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include <glm/glm.hpp>

#include "render/image_io.h"
#include "scene/scene.h"
#include "trace/ray_io.h"
#include "test_support.h"
#include "cli_support.h"
#include "accel/structure.h"
#include "trace/backend.h"

namespace fs = std::filesystem;

namespace {

using namespace cli_test;

// Every --accel spelling: the registered structures, then embree.
std::vector<std::string> every_accel() {
    std::vector<std::string> names = canopy::structure_names();
    names.push_back(canopy::kEmbreeName);
    return names;
}

constexpr float kInf = std::numeric_limits<float>::infinity();


// ---------------------------------------------------------------------------
// Help

TEST_F(Cli, HelpListsSubcommands) {
    const Result r = run({"--help"});
    ASSERT_EQ(r.code, 0) << r;
    EXPECT_NE(r.out.find("render"), std::string::npos) << r;
    EXPECT_NE(r.out.find("trace"), std::string::npos) << r;
}

TEST_F(Cli, RenderHelpListsEveryOption) {
    const Result r = run({"render", "--help"});
    ASSERT_EQ(r.code, 0) << r;
    for (const char* opt : {"--accel", "--width", "--height", "--out", "--device", "--validate", "--reflection-order"})
        EXPECT_NE(r.out.find(opt), std::string::npos) << opt << " missing from\n" << r;
    // The accel choices are named.
    EXPECT_NE(r.out.find("sah"), std::string::npos) << r;
    EXPECT_NE(r.out.find("embree"), std::string::npos) << r;
}

TEST_F(Cli, TraceHelpListsEveryOption) {
    const Result r = run({"trace", "--help"});
    ASSERT_EQ(r.code, 0) << r;
    for (const char* opt : {"--rays", "--out", "--accel", "--cpu", "--text", "--grid-density", "--leaf-size",
                            "--traversal-cost", "--device", "--validate"})
        EXPECT_NE(r.out.find(opt), std::string::npos) << opt << " missing from\n" << r;
    for (const std::string& accel : every_accel()) EXPECT_NE(r.out.find(accel), std::string::npos) << r;
}

TEST_F(Cli, NoSubcommandIsUsageError) {
    const Result r = run({});
    EXPECT_EQ(r.code, 2) << r;
    EXPECT_EQ(r.signal, 0) << r;
}

// ---------------------------------------------------------------------------
// Render

size_t distinct_colours(const canopy::Image& im) {
    return std::set<uint32_t>(im.pixels.begin(), im.pixels.end()).size();
}

// Pixels where some channel differs by more than 1/255.
size_t pixels_differing(const canopy::Image& a, const canopy::Image& b) {
    size_t n = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const int x = int((a.pixels[i] >> (8 * c)) & 0xFFu), y = int((b.pixels[i] >> (8 * c)) & 0xFFu);
            if (std::abs(x - y) > 1) {
                ++n;
                break;
            }
        }
    return n;
}

TEST_F(Cli, ReadmeRenderCommandWritesDefaultSizeImage) {
    const std::string out = path("cornell.png");
    const Result r = run({"render", "--out", out});
    ASSERT_EQ(r.code, 0) << r;
    ASSERT_TRUE(fs::exists(out)) << r;
    const canopy::Image im = canopy::read_png(out);
    EXPECT_EQ(im.width, 800);
    EXPECT_EQ(im.height, 600);
    ASSERT_EQ(im.pixels.size(), size_t(800) * 600);
    EXPECT_GT(distinct_colours(im), 10u) << "the image is (nearly) one colour";
    // The walls are red and green: some pixels are clearly red, some clearly green.
    size_t red = 0, green = 0;
    for (uint32_t p : im.pixels) {
        const int R = p & 0xFF, G = (p >> 8) & 0xFF, B = (p >> 16) & 0xFF;
        red += R > 2 * G + 10 && R > 2 * B + 10;
        green += G > R + 10 && G > B + 10;
    }
    EXPECT_GT(red, im.pixels.size() / 50) << "no red wall";
    EXPECT_GT(green, im.pixels.size() / 50) << "no green wall";

    // stdout names the device and reports primary rays per second.
    const size_t dev = r.out.find("device: ");
    ASSERT_NE(dev, std::string::npos) << r;
    const size_t eol = r.out.find('\n', dev);
    EXPECT_GT(eol, dev + 8 + 2) << "empty device name\n" << r;
    // And the driver that answers (VkPhysicalDeviceDriverProperties), for the figures a run reports.
    EXPECT_NE(r.out.substr(dev, eol - dev).find(", driver "), std::string::npos) << r;
    const size_t mrays = r.out.find("Mrays/s");
    ASSERT_NE(mrays, std::string::npos) << r;
    // "primary rays: N, X Mrays/s": N is every pixel, X a positive number.
    const size_t pr = r.out.find("primary rays: ");
    ASSERT_NE(pr, std::string::npos) << r;
    size_t rays = 0;
    double rate = 0.0;
    ASSERT_EQ(std::sscanf(r.out.c_str() + pr, "primary rays: %zu, %lf Mrays/s", &rays, &rate), 2) << r;
    EXPECT_EQ(rays, size_t(800) * 600) << r;
    EXPECT_GT(rate, 0.0) << r;
    EXPECT_TRUE(std::isfinite(rate)) << r;
}

TEST_F(Cli, RenderWritesCanopyPngByDefault) {
    const Result r = run({"render", "--width", "40", "--height", "30"});
    ASSERT_EQ(r.code, 0) << r;
    const canopy::Image im = canopy::read_png(path("canopy.png"));
    EXPECT_EQ(im.width, 40);
    EXPECT_EQ(im.height, 30);
}

TEST_F(Cli, RenderSahAndEmbreeAgree) {
    const std::string sah = path("sah.png"), embree = path("embree.png");
    const Result a = run({"render", "--accel", "sah", "--out", sah});
    ASSERT_EQ(a.code, 0) << a;
    const Result b = run({"render", "--accel", "embree", "--out", embree});
    ASSERT_EQ(b.code, 0) << b;
    EXPECT_NE(a.out.find("(sah"), std::string::npos) << a;
    EXPECT_NE(b.out.find("(embree"), std::string::npos) << b;
    const canopy::Image ia = canopy::read_png(sah), ib = canopy::read_png(embree);
    // The default scene at the default size, shadows and reflections included.
    ASSERT_EQ(ia.width, 800);
    ASSERT_EQ(ia.height, 600);
    ASSERT_EQ(ib.width, 800);
    ASSERT_EQ(ib.height, 600);
    ASSERT_EQ(ia.pixels.size(), ib.pixels.size());
    EXPECT_NE(a.out.find("shadow rays: "), std::string::npos) << a;
    EXPECT_NE(a.out.find("reflection rays: "), std::string::npos) << a;
    // Not trivially equal because both are broken.
    EXPECT_GT(distinct_colours(ia), 10u);
    EXPECT_GT(distinct_colours(ib), 10u);
    const size_t differ = pixels_differing(ia, ib);
    RecordProperty("differing_pixels", int(differ));
    RecordProperty("distinct_colours", int(distinct_colours(ia)));
    EXPECT_LT(differ, ia.pixels.size() / 1000) << differ << " of " << ia.pixels.size() << " pixels differ";
}

// The numbers after `"key": ` in a JSON text, in order of appearance.
std::vector<double> json_numbers(const std::string& text, const std::string& key) {
    std::vector<double> v;
    const std::string pat = "\"" + key + "\": ";
    for (size_t p = text.find(pat); p != std::string::npos; p = text.find(pat, p + 1))
        v.push_back(std::strtod(text.c_str() + p + pat.size(), nullptr));
    return v;
}

// --json: the counts per kind add up, the waves account for every ray, and a
// scene with neither lights nor mirrors traces exactly W*H rays.
TEST_F(Cli, RenderJsonCountsRaysPerKind) {
    const Result r = run({"render", "--width", "160", "--height", "120", "--out", path("c.png"), "--json", path("c.json")});
    ASSERT_EQ(r.code, 0) << r;
    const std::string j = slurp(path("c.json"));
    for (const char* key : {"\"rays\"", "\"primary\"", "\"shadow\"", "\"reflection\"", "\"reflection_by_depth\"",
                            "\"waves\"", "\"timings_ms\"", "\"kernels\""})
        EXPECT_NE(j.find(key), std::string::npos) << key << " missing in " << j;
    const double primary = json_numbers(j, "primary")[0], shadow = json_numbers(j, "shadow")[0];
    const double reflection = json_numbers(j, "reflection")[0];
    EXPECT_EQ(primary, 160.0 * 120.0) << j;
    EXPECT_GT(shadow, 0.0) << "the built-in scene has a light\n" << j;
    EXPECT_GT(reflection, 0.0) << "the built-in scene has a mirror sphere\n" << j;
    // Every wave's rays, summed, are the three counts.
    const std::vector<double> wave_rays = json_numbers(j, "rays");  // "rays": {...} is not a number: skipped below
    double waves_total = 0.0;
    for (double n : wave_rays) waves_total += n;
    EXPECT_EQ(waves_total, primary + shadow + reflection) << j;

    const Result n = run({"render", (fs::path(CANOPY_SOURCE_DIR) / "scenes" / "no_lights.gltf").string(), "--width", "64",
                          "--height", "48", "--out", path("n.png"), "--json", path("n.json")});
    ASSERT_EQ(n.code, 0) << n;
    const std::string k = slurp(path("n.json"));
    EXPECT_EQ(json_numbers(k, "primary")[0], 64.0 * 48.0) << k;
    EXPECT_EQ(json_numbers(k, "shadow")[0], 0.0) << k;
    EXPECT_EQ(json_numbers(k, "reflection")[0], 0.0) << k;
    EXPECT_EQ(k.find("any-hit"), std::string::npos) << "no shadow rays, so no any-hit pipeline\n" << k;
    EXPECT_EQ(k.find("resolve"), std::string::npos) << k;
}

TEST_F(Cli, RenderMaxDepthBoundsReflections) {
    const std::string scene = (fs::path(CANOPY_SOURCE_DIR) / "scenes" / "facing_mirrors.gltf").string();
    for (int depth : {0, 2, 4}) {
        const Result r = run({"render", scene, "--width", "96", "--height", "72", "--max-depth", std::to_string(depth),
                              "--out", path("m.png"), "--json", path("m.json")});
        ASSERT_EQ(r.code, 0) << r;
        const std::string j = slurp(path("m.json"));
        const size_t open = j.find("\"reflection_by_depth\": [");
        ASSERT_NE(open, std::string::npos) << j;
        const size_t close = j.find(']', open);
        const std::string list = j.substr(open + 24, close - open - 24);
        const int entries = list.empty() ? 0 : int(std::count(list.begin(), list.end(), ',')) + 1;
        EXPECT_EQ(entries, depth) << j;
        if (depth == 0) {
            EXPECT_EQ(json_numbers(j, "reflection")[0], 0.0) << j;
        } else {
            EXPECT_GT(json_numbers(j, "reflection")[0], 0.0) << j;
        }
    }
    EXPECT_EQ(run({"render", scene, "--max-depth", "-1"}).code, 2);
}

TEST_F(Cli, RenderLightOptionAddsAPointLight) {
    const std::string scene = (fs::path(CANOPY_SOURCE_DIR) / "scenes" / "no_lights.gltf").string();
    const Result r = run({"render", scene, "--width", "64", "--height", "48", "--light", "0,3,0,2", "--out", path("l.png"),
                          "--json", path("l.json")});
    ASSERT_EQ(r.code, 0) << r;
    EXPECT_GT(json_numbers(slurp(path("l.json")), "shadow")[0], 0.0) << r;
    for (const char* bad : {"1,2", "1,2,x", "1,2,3,-1", "1,2,3,4,5", "nan,0,0"}) {
        const Result b = run({"render", scene, "--light", bad, "--out", path("bad.png")});
        EXPECT_EQ(b.code, 2) << bad << "\n" << b;
        EXPECT_NE(b.err.find("--light"), std::string::npos) << b;
        EXPECT_FALSE(fs::exists(path("bad.png"))) << bad;
    }
}

// The progress bar: quiet when stderr is not a terminal (every run() here),
// drawn on a pseudo-terminal (util-linux `script`) for a render long enough.
TEST_F(Cli, ProgressBarOnlyOnATerminal) {
    const Result quiet = run({"render", "--width", "800", "--height", "600", "--out", path("q.png")});
    ASSERT_EQ(quiet.code, 0) << quiet;
    EXPECT_EQ(quiet.err.find("rendering ["), std::string::npos) << quiet;
    EXPECT_EQ(quiet.out.find("rendering ["), std::string::npos) << quiet;
    if (std::system("command -v script >/dev/null 2>&1") != 0) GTEST_SKIP() << "util-linux `script` is not installed";
    // A sandbox without /dev/pts cannot give `script` a terminal at all.
    if (std::system("script -qec true /dev/null >/dev/null 2>&1") != 0)
        GTEST_SKIP() << "no pseudo-terminal available here (`script -qec true` fails); the quiet case above was checked";
    const std::string log = path("tty.log");
    const std::string cmd = "script -qec '" + std::string(CANOPY_BINARY) + " render --width 1600 --height 1200 --out " +
                            path("t.png") + "' " + log + " >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    const std::string typed = slurp(log);
    EXPECT_NE(typed.find("rendering ["), std::string::npos) << "no progress bar on a terminal:\n" << typed;
    EXPECT_NE(typed.find("100%"), std::string::npos) << typed;
}

// --any-hit: the same hit/miss answer as closest-hit on every structure and on Embree.
TEST_F(Cli, TraceAnyHitAgreesWithClosestOnHitOrMiss) {
    const Result s = run({"render", "--width", "80", "--height", "60", "--out", path("s.png"), "--save-rays", path("rays")});
    ASSERT_EQ(s.code, 0) << s;
    const std::string rays = path("rays/shadow_d0.rays");
    ASSERT_TRUE(fs::exists(rays)) << s;
    const std::vector<canopy::Hit> saved = canopy::read_hits(path("rays/shadow_d0.hits"), false);
    size_t occluded = 0;
    for (const canopy::Hit& h : saved) occluded += canopy::is_hit(h);
    EXPECT_GT(occluded, 0u) << "the built-in scene's shadow rays include occluded ones";
    EXPECT_LT(occluded, saved.size());
    for (const std::string& accel : every_accel()) {
        const Result c = run({"trace", "builtin", "--accel", accel, "--rays", rays, "--out", path("c.hits")});
        ASSERT_EQ(c.code, 0) << c;
        const Result a = run({"trace", "builtin", "--accel", accel, "--any-hit", "--rays", rays, "--out", path("a.hits")});
        ASSERT_EQ(a.code, 0) << a;
        const std::vector<canopy::Hit> ch = canopy::read_hits(path("c.hits"), false), ah = canopy::read_hits(path("a.hits"), false);
        ASSERT_EQ(ch.size(), saved.size());
        ASSERT_EQ(ah.size(), saved.size());
        size_t differ = 0, vs_render = 0;
        for (size_t i = 0; i < ch.size(); ++i) {
            differ += canopy::is_hit(ch[i]) != canopy::is_hit(ah[i]);
            vs_render += canopy::is_hit(ah[i]) != canopy::is_hit(saved[i]);
        }
        EXPECT_EQ(differ, 0u) << accel;
        // The render traced these with SAH; another structure may differ only on a rare tie.
        EXPECT_LE(vs_render * 1000, saved.size()) << accel;
    }
}

TEST_F(Cli, RenderHonoursWidthAndHeight) {
    const std::string out = path("small.png");
    const Result r = run({"render", "--width", "64", "--height", "48", "--out", out});
    ASSERT_EQ(r.code, 0) << r;
    const canopy::Image im = canopy::read_png(out);
    EXPECT_EQ(im.width, 64);
    EXPECT_EQ(im.height, 48);
    EXPECT_EQ(im.pixels.size(), size_t(64) * 48);
    EXPECT_GT(distinct_colours(im), 10u);
    EXPECT_NE(r.out.find("64x48"), std::string::npos) << r;
}

// ---------------------------------------------------------------------------
// Bad input

TEST_F(Cli, RenderMissingSceneFile) {
    const Result r = run({"render", "/nonexistent/x.glb", "--out", path("x.png")});
    expect_input_error(r, "/nonexistent/x.glb", {"no such file", "not found", "cannot open", "No such file"});
    EXPECT_FALSE(fs::exists(path("x.png")));
}

TEST_F(Cli, RenderTextFileThatIsNotGltf) {
    write_file("x.gltf", "this is not a glTF file\njust some words { and a brace\n");
    const Result r = run({"render", path("x.gltf"), "--out", path("x.png")});
    expect_input_error(r, "x.gltf", {"glTF", "JSON", "json", "parse"});
    EXPECT_FALSE(fs::exists(path("x.png")));
}

TEST_F(Cli, RenderRandomBytesThatAreNotGlb) {
    std::mt19937 rng(7);
    std::string bytes(4096, '\0');
    for (char& c : bytes) c = char(rng() & 0xFF);
    bytes[0] = 'x';  // surely not the "glTF" magic
    write_file("y.glb", bytes);
    const Result r = run({"render", path("y.glb"), "--out", path("y.png")});
    expect_input_error(r, "y.glb", {"glTF", "magic", "binary"});
    EXPECT_FALSE(fs::exists(path("y.png")));
}

std::string base64(const std::string& in) {
    static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        const uint32_t n = (uint32_t(uint8_t(in[i])) << 16) | (uint32_t(uint8_t(in[i + 1])) << 8) | uint8_t(in[i + 2]);
        out += table[(n >> 18) & 63];
        out += table[(n >> 12) & 63];
        out += table[(n >> 6) & 63];
        out += table[n & 63];
    }
    if (i + 1 == in.size()) {
        const uint32_t n = uint32_t(uint8_t(in[i])) << 16;
        out += table[(n >> 18) & 63];
        out += table[(n >> 12) & 63];
        out += "==";
    } else if (i + 2 == in.size()) {
        const uint32_t n = (uint32_t(uint8_t(in[i])) << 16) | (uint32_t(uint8_t(in[i + 1])) << 8);
        out += table[(n >> 18) & 63];
        out += table[(n >> 12) & 63];
        out += table[(n >> 6) & 63];
        out += '=';
    }
    return out;
}

TEST(Base64, KnownVectors) {  // the encoder the glTF tests rely on
    EXPECT_EQ(base64(""), "");
    EXPECT_EQ(base64("f"), "Zg==");
    EXPECT_EQ(base64("fo"), "Zm8=");
    EXPECT_EQ(base64("foo"), "Zm9v");
    EXPECT_EQ(base64("foobar"), "Zm9vYmFy");
    EXPECT_EQ(base64(std::string("\xff\xfe\x00", 3)), "//4A");
}

// A one-primitive glTF with three embedded float positions and the given mode.
std::string one_primitive_gltf(int mode) {
    const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const std::string buf(reinterpret_cast<const char*>(pos), sizeof pos);
    return std::string(R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)") +
           R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":)" + std::to_string(mode) + "}]}]," +
           R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",)" +
           R"("min":[0,0,0],"max":[1,1,0]}],)" + R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],)" +
           R"("buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,)" + base64(buf) + R"("}]})";
}

TEST_F(Cli, RenderGltfWithoutTriangles) {
    write_file("points.gltf", one_primitive_gltf(0));  // mode 0: POINTS
    const Result r = run({"render", path("points.gltf"), "--out", path("p.png")});
    expect_input_error(r, "points.gltf", {"triangle"});
    EXPECT_FALSE(fs::exists(path("p.png")));
}

TEST_F(Cli, RenderSameGltfWithTrianglesWorks) {
    // The control for the test above: the very same file with mode 4 is valid.
    write_file("tri.gltf", one_primitive_gltf(4));
    const std::string out = path("t.png");
    const Result r = run({"render", path("tri.gltf"), "--width", "32", "--height", "24", "--out", out});
    ASSERT_EQ(r.code, 0) << r;
    EXPECT_NE(r.out.find("1 triangles"), std::string::npos) << r;
    const canopy::Image im = canopy::read_png(out);
    EXPECT_EQ(im.width, 32);
    EXPECT_EQ(im.height, 24);
}

TEST_F(Cli, TraceRayFileNotMultipleOf32Bytes) {
    write_file("bad.bin", std::string(33, '\0'));
    const Result r = run({"trace", "builtin", "--rays", path("bad.bin"), "--out", path("hits.bin")});
    expect_input_error(r, "bad.bin", {"multiple", "32"});
    EXPECT_FALSE(fs::exists(path("hits.bin")));
}

TEST_F(Cli, TraceMissingRayFile) {
    const Result r = run({"trace", "builtin", "--rays", path("nope.bin"), "--out", path("hits.bin")});
    expect_input_error(r, "nope.bin", {"cannot open", "No such file", "no such file"});
}

TEST_F(Cli, UnknownAccelIsUsageError) {
    // And an unknown reflection order: named in the message, nothing written.
    for (const auto& [option, value, said] : {std::tuple{"--accel", "bogus", "bogus"},
                                              std::tuple{"--reflection-order", "shuffled", "--reflection-order shuffled"}}) {
        const Result a = run({"render", option, value, "--out", path("b.png")});
        EXPECT_EQ(a.code, 2) << a;
        EXPECT_EQ(a.signal, 0) << a;
        EXPECT_NE(a.err.find(said), std::string::npos) << a;
        EXPECT_FALSE(fs::exists(path("b.png")));
    }

    write_file("one.bin", std::string(32, '\0'));
    const Result b = run({"trace", "builtin", "--rays", path("one.bin"), "--out", path("h.bin"), "--accel", "bvh4"});
    EXPECT_EQ(b.code, 2) << b;
    EXPECT_EQ(b.signal, 0) << b;
    EXPECT_NE(b.err.find("bvh4"), std::string::npos) << b;
    EXPECT_FALSE(fs::exists(path("h.bin")));
}

TEST_F(Cli, BadWidthIsUsageError) {
    for (const char* w : {"0", "-5", "abc", "100000"}) {
        const Result r = run({"render", "--width", w, "--out", path("w.png")});
        EXPECT_EQ(r.code, 2) << "--width " << w << "\n" << r;
        EXPECT_EQ(r.signal, 0) << r;
    }
    EXPECT_FALSE(fs::exists(path("w.png")));
}

// ---------------------------------------------------------------------------
// Trace

// 2000 rays from near the camera into the box, then rays that surely miss.
struct RaySet {
    std::vector<canopy::Ray> rays;
    size_t into_box = 0;  // rays [0, into_box) aim at points inside [0,1]^3
    std::vector<size_t> away;       // rays that point away from the scene
    std::vector<size_t> too_short;  // rays into the box whose tmax ends before it
};

RaySet make_rays() {
    RaySet s;
    std::mt19937 rng(2024);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    const glm::vec3 o(0.5f, 0.5f, 2.0f);
    for (int i = 0; i < 2000; ++i) {
        const glm::vec3 target(unit(rng), unit(rng), unit(rng));
        s.rays.push_back(canopy::make_ray(o, glm::normalize(target - o), 0.0f, kInf));
    }
    s.into_box = s.rays.size();
    for (glm::vec3 d : {glm::vec3(0, 0, 1), glm::vec3(0.3f, -0.2f, 1), glm::vec3(-1, 0, 0.1f), glm::vec3(0, 1, 0)}) {
        s.away.push_back(s.rays.size());
        s.rays.push_back(canopy::make_ray(o, glm::normalize(d), 0.0f, kInf));
    }
    // Straight at the back wall, but tmax stops short of the box's open side (z = 1).
    s.too_short.push_back(s.rays.size());
    s.rays.push_back(canopy::make_ray(o, glm::vec3(0, 0, -1), 0.0f, 0.9f));
    // ... or tmin starts beyond the back wall (z = 0).
    s.too_short.push_back(s.rays.size());
    s.rays.push_back(canopy::make_ray(o, glm::vec3(0, 0, -1), 2.5f, kInf));
    return s;
}

bool rel_close(float a, float b, float rel) { return std::fabs(a - b) <= rel * std::max(std::fabs(a), std::fabs(b)); }

// Every hit is a real hit on its triangle: the barycentric point is where the ray is at t.
void expect_hits_on_triangles(const std::vector<canopy::Hit>& hits, const std::vector<canopy::Ray>& rays,
                              const canopy::TriangleSoup& soup, const char* name) {
    size_t bad = 0;
    for (size_t i = 0; i < hits.size() && bad < 10; ++i) {
        const canopy::Hit& h = hits[i];
        if (!canopy::is_hit(h)) {
            if (h.t != kInf) ++bad, ADD_FAILURE() << name << " ray " << i << ": miss with t = " << h.t;
            continue;
        }
        if (h.triangle >= soup.size()) {
            ++bad, ADD_FAILURE() << name << " ray " << i << ": triangle id " << h.triangle << " out of range";
            continue;
        }
        const canopy::Triangle& tri = soup.triangles[h.triangle];
        const glm::vec3 p_bary = (1.0f - h.u - h.v) * tri.v[0] + h.u * tri.v[1] + h.v * tri.v[2];
        const glm::vec3 p_ray = canopy::origin(rays[i]) + h.t * canopy::direction(rays[i]);
        const bool ok = h.t >= rays[i].tmin && h.t <= rays[i].tmax && h.u >= -1e-5f && h.v >= -1e-5f &&
                        h.u + h.v <= 1.0f + 1e-5f && glm::length(p_bary - p_ray) < 1e-4f;
        if (!ok)
            ++bad, ADD_FAILURE() << name << " ray " << i << ": hit t=" << h.t << " tri=" << h.triangle << " u=" << h.u
                                 << " v=" << h.v << " is not on its triangle (distance "
                                 << glm::length(p_bary - p_ray) << ")";
    }
}

// Hit/miss agreement and t where both hit.
void expect_same_hits(const std::vector<canopy::Hit>& a, const std::vector<canopy::Hit>& b, const char* na,
                      const char* nb) {
    ASSERT_EQ(a.size(), b.size());
    size_t disagree = 0, ids_differ = 0, t_differs = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        if (canopy::is_hit(a[i]) != canopy::is_hit(b[i])) {
            ++disagree;
            continue;
        }
        if (!canopy::is_hit(a[i])) continue;
        if (a[i].triangle != b[i].triangle) {
            ++ids_differ;
            if (!rel_close(a[i].t, b[i].t, 1e-5f)) {
                ++t_differs;
                ADD_FAILURE() << na << " and " << nb << " hit different triangles (" << a[i].triangle << ", "
                              << b[i].triangle << ") at different t (" << a[i].t << ", " << b[i].t << ") for ray "
                              << i;
            }
        } else {
            EXPECT_TRUE(rel_close(a[i].t, b[i].t, 1e-4f))
                << na << " and " << nb << " hit triangle " << a[i].triangle << " at t " << a[i].t << " vs " << b[i].t
                << " for ray " << i;
        }
    }
    ::testing::Test::RecordProperty(std::string(na) + "_" + nb + "_hit_miss_disagree", int(disagree));
    ::testing::Test::RecordProperty(std::string(na) + "_" + nb + "_ids_differ", int(ids_differ));
    EXPECT_LE(disagree * 1000, a.size()) << na << " and " << nb << " disagree on hit/miss for " << disagree << " of "
                                         << a.size() << " rays";
    EXPECT_LE(ids_differ * 100, a.size()) << ids_differ << " rays hit different triangles";
}

TEST_F(Cli, TraceEveryStructureAgrees) {
    const RaySet set = make_rays();
    const std::string rays = path("r.bin");
    canopy::write_rays(rays, set.rays, false);
    ASSERT_EQ(fs::file_size(rays), set.rays.size() * 32);

    std::vector<std::vector<canopy::Hit>> all;
    const canopy::Scene scene = canopy::builtin_cornell_box();
    // The CPU reference of the default structure first: everything else is
    // compared with it; then every structure on the GPU, Embree, and the other
    // structures' CPU references.
    const std::string first = canopy::default_structure().name;
    std::vector<std::vector<std::string>> configs{{"--accel", first, "--cpu"}};
    for (const std::string& name : every_accel()) configs.push_back({"--accel", name});
    for (const std::string& name : canopy::structure_names())
        if (name != first) configs.push_back({"--accel", name, "--cpu"});
    for (const std::vector<std::string>& config : configs) {
        std::string accel;
        for (const std::string& word : config) accel += word == "--accel" ? "" : (accel.empty() ? "" : " ") + word;
        const std::string out = path("h_" + std::to_string(all.size()) + ".bin");
        std::vector<std::string> args{"trace", "builtin", "--rays", rays, "--out", out};
        args.insert(args.end(), config.begin(), config.end());
        const Result r = run(args);
        ASSERT_EQ(r.code, 0) << accel << ": " << r;
        ASSERT_TRUE(fs::exists(out)) << r;
        EXPECT_EQ(fs::file_size(out), set.rays.size() * 16) << accel;
        std::vector<canopy::Hit> hits = canopy::read_hits(out, false);
        ASSERT_EQ(hits.size(), set.rays.size()) << accel;
        // The summary line counts the rays.
        EXPECT_NE(r.err.find(std::to_string(set.rays.size()) + " rays"), std::string::npos) << r;

        SCOPED_TRACE(accel);
        EXPECT_EQ(r.err.find("GPU") != std::string::npos, canopy::find_structure(accel) != nullptr) << r;
        for (size_t i : set.away) {
            EXPECT_FALSE(canopy::is_hit(hits[i])) << "ray " << i << " points away but hit " << hits[i].triangle;
            EXPECT_EQ(hits[i].triangle, 0xFFFFFFFFu) << "ray " << i;
            EXPECT_EQ(hits[i].t, kInf) << "ray " << i;
        }
        for (size_t i : set.too_short) {
            EXPECT_FALSE(canopy::is_hit(hits[i])) << "ray " << i << " is outside [tmin, tmax] but hit t=" << hits[i].t;
            EXPECT_EQ(hits[i].t, kInf) << "ray " << i;
        }
        size_t into = 0;
        for (size_t i = 0; i < set.into_box; ++i) into += canopy::is_hit(hits[i]);
        // The box is closed but for its +z side, which the rays enter through: all hit.
        EXPECT_GE(into * 1000, set.into_box * 999) << into << " of " << set.into_box << " rays into the box hit";
        expect_hits_on_triangles(hits, set.rays, scene.soup, accel.c_str());
        if (!all.empty()) {
            expect_same_hits(all[0], hits, "sah --cpu", accel.c_str());
            // Our structures find the very same triangles as the reference.
            size_t same_tri = 0;
            for (size_t i = 0; i < hits.size(); ++i) same_tri += hits[i].triangle == all[0][i].triangle;
            EXPECT_GE(same_tri * 1000, hits.size() * 999);
        }
        all.push_back(std::move(hits));
    }
    ASSERT_EQ(all.size(), configs.size());
}

TEST_F(Cli, TraceTextModeMatchesBinaryMode) {
    const RaySet set = make_rays();
    canopy::write_rays(path("r.bin"), set.rays, false);
    canopy::write_rays(path("r.txt"), set.rays, true);
    const Result b = run({"trace", "builtin", "--rays", path("r.bin"), "--out", path("h.bin"), "--accel", "sah", "--cpu"});
    ASSERT_EQ(b.code, 0) << b;
    const Result t =
        run({"trace", "builtin", "--rays", path("r.txt"), "--out", path("h.txt"), "--accel", "sah", "--cpu", "--text"});
    ASSERT_EQ(t.code, 0) << t;
    const std::vector<canopy::Hit> hb = canopy::read_hits(path("h.bin"), false);
    const std::vector<canopy::Hit> ht = canopy::read_hits(path("h.txt"), true);
    ASSERT_EQ(hb.size(), set.rays.size());
    ASSERT_EQ(ht.size(), set.rays.size());
    // The text hit file really is text: one line of 4 fields per ray.
    const std::string text = slurp(path("h.txt"));
    EXPECT_EQ(count_lines(text), int(set.rays.size()));
    EXPECT_EQ(text.find('\0'), std::string::npos);
    size_t hits = 0;
    for (size_t i = 0; i < hb.size(); ++i) {
        hits += canopy::is_hit(hb[i]);
        EXPECT_EQ(std::memcmp(&hb[i], &ht[i], sizeof(canopy::Hit)), 0)
            << "ray " << i << ": binary t=" << hb[i].t << " id=" << hb[i].triangle << " u=" << hb[i].u
            << " v=" << hb[i].v << ", text t=" << ht[i].t << " id=" << ht[i].triangle << " u=" << ht[i].u
            << " v=" << ht[i].v;
    }
    EXPECT_GE(hits, set.into_box * 999 / 1000);
}

TEST_F(Cli, TraceAccelNameIsCaseInsensitive) {
    // The option accepts SAH (ignore_case); it must then run the GPU tracer, not
    // silently fall through to another one.
    const RaySet set = make_rays();
    canopy::write_rays(path("r.bin"), set.rays, false);
    const Result r = run({"trace", "builtin", "--rays", path("r.bin"), "--out", path("h.bin"), "--accel", "SAH"});
    if (r.code == 2) return;  // rejecting it would be fine too
    ASSERT_EQ(r.code, 0) << r;
    EXPECT_NE(r.err.find("GPU"), std::string::npos) << "--accel SAH did not run the GPU tracer\n" << r;
}

}  // namespace

// ---------------------------------------------------------------------------
// The project's own scenes

TEST_F(Cli, ProjectScenesRenderAndAgreeWithEmbree) {
    size_t scenes = 0;
    for (const auto& entry : fs::directory_iterator(fs::path(CANOPY_SOURCE_DIR) / "scenes")) {
        const std::string ext = entry.path().extension().string();
        if (ext != ".gltf" && ext != ".glb") continue;
        ++scenes;
        const std::string sah = path("sah.png"), embree = path("embree.png"), file = entry.path().string();
        const Result a = run({"render", file, "--width", "320", "--height", "240", "--out", sah});
        ASSERT_EQ(a.code, 0) << a;
        const Result b = run({"render", file, "--accel", "embree", "--width", "320", "--height", "240", "--out", embree});
        ASSERT_EQ(b.code, 0) << b;
        const canopy::Image ia = canopy::read_png(sah), ib = canopy::read_png(embree);
        // lights_behind.gltf is meant to be flat: every light is behind its only surface.
        if (entry.path().filename() != "lights_behind.gltf") {
            EXPECT_GT(distinct_colours(ia), 10u) << file;
        }
        const size_t differ = pixels_differing(ia, ib);
        EXPECT_LT(differ, ia.pixels.size() / 1000) << file << ": " << differ << " pixels differ";
    }
    EXPECT_GE(scenes, 1u) << "scenes/ holds no glTF file";
}

// ---------------------------------------------------------------------------
// stats

TEST_F(Cli, StatsPrintsEveryStructureAndWritesJson) {
    const std::string json = path("s.json");
    const Result r = run({"stats", "builtin", "--json", json, "--repeat", "1"});
    ASSERT_EQ(r.code, 0) << r;
    std::vector<std::string> rows = canopy::structure_names();
    for (const char* embree : {"embree-low", "embree-medium", "embree-high", "embree-bvh2"}) rows.push_back(embree);
    for (const std::string& row : rows)
        EXPECT_NE(r.out.find("\n" + row + " "), std::string::npos) << row << " row missing\n" << r;
    const std::string text = slurp(json);
    ASSERT_FALSE(text.empty());
    EXPECT_EQ(text.front(), '{');
    EXPECT_NE(text.find("\"triangles\": " + std::to_string(canopy::builtin_cornell_box().soup.size())), std::string::npos)
        << text;
    // Every structure once, SAH cost only where it is defined.
    const canopy::TriangleSoup soup = canopy::builtin_cornell_box().soup;
    for (const std::string& name : rows) {
        const size_t at = text.find("{\"name\": \"" + name + "\"");
        ASSERT_NE(at, std::string::npos) << name << "\n" << text;
        const std::string entry = text.substr(at, text.find('}', at) - at);
        EXPECT_NE(entry.find("\"build_ms\": "), std::string::npos) << entry;
        EXPECT_NE(entry.find("\"bytes\": "), std::string::npos) << entry;
        const bool has_sah = entry.find("\"sah_cost\": ") != std::string::npos;
        // As the structure's own statistics have it (Embree's binary BVH has one too).
        const canopy::StructureType* type = canopy::find_structure(name);
        const bool defined = type ? canopy::build_structure(soup, *type).stats.sah_cost.has_value() : name == "embree-bvh2";
        EXPECT_EQ(has_sah, defined) << entry;
    }
    // Brackets balance: the file is one JSON object.
    EXPECT_EQ(std::count(text.begin(), text.end(), '{'), std::count(text.begin(), text.end(), '}'));
    EXPECT_EQ(std::count(text.begin(), text.end(), '['), std::count(text.begin(), text.end(), ']'));
}

TEST_F(Cli, StatsWithAccelShowsThatStructureOnly) {
    for (const canopy::StructureType* type : canopy::structures()) {
        std::vector<std::string> args{"stats", "builtin", "--accel", type->name, "--repeat", "1"};
        for (const canopy::Knob& k : type->knobs) {  // its own knobs, at values other than their defaults
            args.push_back(k.name);
            if (!k.choices.empty()) args.push_back(k.choices[size_t(k.value + 1) % k.choices.size()]);
            else args.push_back(k.integer ? std::to_string(int(k.value) + 1) : std::to_string(k.value * 0.75));
        }
        const Result r = run(args);
        ASSERT_EQ(r.code, 0) << r;
        for (const std::string& name : canopy::structure_names())
            EXPECT_EQ(r.out.find("\n" + name + " ") != std::string::npos, name == type->name) << name << ": " << r;
        EXPECT_NE(r.out.find("\nembree-medium "), std::string::npos) << r;
    }
}

// --traversal-cost reaches every builder that declares it (the BVHs): dearer
// node visits, fewer leaves.
TEST_F(Cli, TraversalCostMakesFewerLeaves) {
    const auto leaves = [&](const char* cost, const char* accel) {
        const std::string json = path(std::string("tc") + cost + accel + ".json");
        const Result r = run({"stats", "builtin", "--accel", accel, "--repeat", "1", "--traversal-cost", cost, "--json", json});
        EXPECT_EQ(r.code, 0) << r;
        const std::string text = slurp(json);
        const size_t at = text.find(std::string("{\"name\": \"") + accel + "\"");
        const size_t field = text.find("\"leaves\": ", at);
        EXPECT_NE(field, std::string::npos) << text;
        return field == std::string::npos ? 0L : std::stol(text.substr(field + 10));
    };
    size_t declared = 0;
    for (const canopy::StructureType* type : canopy::structures()) {
        if (std::none_of(type->knobs.begin(), type->knobs.end(),
                         [](const canopy::Knob& k) { return k.name == "--traversal-cost"; }))
            continue;
        ++declared;
        const char* accel = type->name.c_str();
        const long cheap = leaves("1", accel), dear = leaves("4", accel);
        EXPECT_GT(dear, 0) << accel;
        EXPECT_LT(dear * 2, cheap) << accel << ": " << dear << " leaves at C_trav 4, " << cheap << " at 1";
    }
    EXPECT_GT(declared, 0u);
    const Result bad = run({"stats", "builtin", "--traversal-cost", "0"});
    EXPECT_EQ(bad.code, 2) << bad;
}

// A choice knob is spelled by name: --kd-split median builds the lecture's
// median-split tree (another shape than the SAH's), an unknown name is a
// usage error listing the choices, and `canopy structures --json` lists them.
TEST_F(Cli, ChoiceKnobTakesItsNames) {
    const auto nodes = [&](const char* split) {
        const std::string json = path(std::string("kd-") + split + ".json");
        const Result r = run({"stats", "builtin", "--accel", "kdtree", "--repeat", "1", "--kd-split", split, "--json", json});
        EXPECT_EQ(r.code, 0) << r;
        const std::string text = slurp(json);
        const size_t field = text.find("\"nodes\": ");
        EXPECT_NE(field, std::string::npos) << text;
        return field == std::string::npos ? 0L : std::stol(text.substr(field + 9));
    };
    const long sah = nodes("sah"), median = nodes("median");
    EXPECT_GT(sah, 0);
    EXPECT_GT(median, 0);
    EXPECT_NE(sah, median);
    const Result bad = run({"stats", "builtin", "--accel", "kdtree", "--kd-split", "middle"});
    EXPECT_EQ(bad.code, 2) << bad;
    EXPECT_NE(bad.err.find("middle"), std::string::npos) << bad;
    const std::string json = path("structures.json");
    const Result listed = run({"structures", "--json", json});
    EXPECT_EQ(listed.code, 0) << listed;
    EXPECT_NE(slurp(json).find("\"choices\": [\"sah\", \"median\"]"), std::string::npos) << slurp(json);
}

TEST_F(Cli, StatsMissingSceneIsInputError) {
    const Result r = run({"stats", "/nonexistent/x.glb"});
    expect_input_error(r, "/nonexistent/x.glb", {"no such file", "cannot open"});
}

TEST_F(Cli, DeviceChoice) {
    const Result ok = run({"render", "--device", "0", "--width", "32", "--height", "24", "--out", path("d.png")});
    ASSERT_EQ(ok.code, 0) << ok;
    EXPECT_NE(ok.out.find("device: "), std::string::npos) << ok;
    const Result bad = run({"render", "--device", "99", "--out", path("e.png")});
    EXPECT_EQ(bad.code, 2) << bad;
    EXPECT_EQ(count_lines(bad.err), 1) << bad;
    EXPECT_NE(bad.err.find("--device 99"), std::string::npos) << bad;
    EXPECT_FALSE(fs::exists(path("e.png")));
}

TEST_F(Cli, TraceDegenerateRaysMissOnEveryTracer) {
    // NaN, zero direction, tmin > tmax, infinite origin: documented as misses.
    write_file("bad.txt",
               "nan 0.5 3  0 0 -1  0 inf\n"
               "0.5 0.5 3  0 nan -1  0 inf\n"
               "0.5 0.5 3  0 0 0  0 inf\n"
               "0.5 0.5 3  0 0 -1  5 1\n"
               "inf 0.5 0.5  -1 0 0  0 inf\n"
               "0.5 0.5 3  0 0 -1  0 inf\n");
    for (const std::string& accel : every_accel()) {
        const std::string out = path("h_" + accel + ".txt");
        const Result r = run({"trace", "builtin", "--rays", path("bad.txt"), "--out", out, "--accel", accel, "--text"});
        ASSERT_EQ(r.code, 0) << accel << ": " << r;
        const std::vector<canopy::Hit> hits = canopy::read_hits(out, true);
        ASSERT_EQ(hits.size(), 6u) << accel;
        for (size_t i = 0; i < 5; ++i) EXPECT_FALSE(canopy::is_hit(hits[i])) << accel << ", ray " << i;
        EXPECT_TRUE(canopy::is_hit(hits[5])) << accel << ": the sane ray must still hit";
    }
}

namespace {
using namespace cli_test;

// --accuracy picks a preset and each knob overrides it: the JSON says which
// tests ran, and the kernels line which SPIR-V (the contracted variant for
// Moller-Trumbore) and which origin method the shade kernel was specialised for.
TEST_F(Cli, AccuracyKnobsOverrideThePreset) {
    struct Case {
        std::vector<std::string> flags;
        const char *triangle, *box, *origin, *trace_kernel;
    };
    const Case cases[] = {
        {{}, "watertight", "robust", "offset", "trace_bvh closest-hit"},
        {{"--accuracy", "fast"}, "mt", "plain", "epsilon", "trace_bvh_contracted closest-hit"},
        {{"--accuracy", "fast", "--triangle", "watertight"}, "watertight", "plain", "epsilon", "trace_bvh closest-hit"},
        {{"--accuracy", "robust", "--triangle", "mt", "--origin", "epsilon", "--epsilon", "0.01"}, "mt", "robust",
         "epsilon", "trace_bvh_contracted closest-hit"},
    };
    for (const Case& c : cases) {
        std::vector<std::string> args = {"render", "--width", "40", "--height", "30", "--json", "a.json", "--validate"};
        args.insert(args.end(), c.flags.begin(), c.flags.end());
        const Result r = run(args);
        ASSERT_EQ(r.code, 0) << r;
        const std::string json = slurp(path("a.json"));
        EXPECT_NE(json.find(std::string("\"triangle\": \"") + c.triangle + "\""), std::string::npos) << json;
        EXPECT_NE(json.find(std::string("\"box\": \"") + c.box + "\""), std::string::npos) << json;
        EXPECT_NE(json.find(std::string("\"origin\": \"") + c.origin + "\""), std::string::npos) << json;
        EXPECT_NE(r.out.find(c.trace_kernel), std::string::npos) << r;
        EXPECT_NE(r.out.find(std::string("origin=") + c.origin), std::string::npos) << r;
    }
    const Result bad = run({"render", "--box", "wobbly"});
    EXPECT_EQ(bad.code, 2) << bad;
    EXPECT_NE(bad.err.find("--box"), std::string::npos) << bad;
}

}  // namespace
