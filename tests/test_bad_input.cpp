// Bad input, limits and faults, end to end: each case runs the `canopy`
// program and checks its exit code, its one-line message (naming the file, the
// object and the problem), and that nothing on disk was touched: an existing
// output file is never replaced by a partial one. The loader's every message
// is tested in test_gltf_loader; here it is the program's answer.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "cli_support.h"
#include "render/image_io.h"
#include "trace/ray_io.h"

namespace {

using namespace cli_test;

std::string base64(const std::string& in) {
    static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (size_t i = 0; i < in.size(); i += 3) {
        uint32_t n = uint32_t(uint8_t(in[i])) << 16;
        if (i + 1 < in.size()) n |= uint32_t(uint8_t(in[i + 1])) << 8;
        if (i + 2 < in.size()) n |= uint8_t(in[i + 2]);
        out += table[(n >> 18) & 63];
        out += table[(n >> 12) & 63];
        out += i + 1 < in.size() ? table[(n >> 6) & 63] : '=';
        out += i + 2 < in.size() ? table[n & 63] : '=';
    }
    return out;
}

std::string floats(const std::vector<float>& v) { return std::string(reinterpret_cast<const char*>(v.data()), v.size() * 4); }

// A small glTF: one node, one mesh whose primitives all use accessor 0
// (POSITION, the given floats) and, when `indices` is set, accessor 1 (uint16).
// `extra` is spliced into the top-level object, `primitive_extra` into each
// primitive. The buffer is embedded unless `buffer_uri` names a file.
struct Gltf {
    std::vector<float> positions{0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 2, 1, 0, 1, 2, 0};
    std::vector<uint16_t> indices;
    std::vector<int> modes{4};
    std::string extra, buffer_uri, primitive_extra;

    std::string bin() const {
        std::string b = floats(positions);
        b += std::string(reinterpret_cast<const char*>(indices.data()), indices.size() * 2);
        while (b.size() % 4) b += '\0';
        return b;
    }
    std::string json(bool glb = false) const {
        const size_t pos_bytes = positions.size() * 4;
        std::string prims;
        for (size_t i = 0; i < modes.size(); ++i) {
            prims += std::string(i ? "," : "") + R"({"attributes":{"POSITION":0},"mode":)" + std::to_string(modes[i]);
            if (!indices.empty()) prims += R"(,"indices":1)";
            prims += primitive_extra + "}";
        }
        std::string accessors = R"([{"bufferView":0,"componentType":5126,"count":)" +
                                std::to_string(positions.size() / 3) + R"(,"type":"VEC3"})";
        std::string views = R"([{"buffer":0,"byteOffset":0,"byteLength":)" + std::to_string(pos_bytes) + "}";
        if (!indices.empty()) {
            accessors += R"(,{"bufferView":1,"componentType":5123,"count":)" + std::to_string(indices.size()) +
                         R"(,"type":"SCALAR"})";
            views += R"(,{"buffer":0,"byteOffset":)" + std::to_string(pos_bytes) + R"(,"byteLength":)" +
                     std::to_string(indices.size() * 2) + "}";
        }
        const std::string data = bin();
        std::string buffer = R"({"byteLength":)" + std::to_string(data.size());
        if (!glb) buffer += R"(,"uri":")" + (buffer_uri.empty() ? "data:application/octet-stream;base64," + base64(data) : buffer_uri) + "\"";
        buffer += "}";
        return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
               R"("meshes":[{"primitives":[)" + prims + "]}],\"accessors\":" + accessors + "],\"bufferViews\":" + views +
               "],\"buffers\":[" + buffer + "]" + extra + "}";
    }
    std::string glb() const {
        std::string j = json(true), b = bin();
        while (j.size() % 4) j += ' ';
        auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
        const uint32_t total = 12 + 8 + uint32_t(j.size()) + 8 + uint32_t(b.size());
        return "glTF" + u32(2) + u32(total) + u32(uint32_t(j.size())) + "JSON" + j + u32(uint32_t(b.size())) + "BIN" +
               std::string(1, '\0') + b;
    }
};

class BadInput : public Cli {
protected:
    void SetUp() override {
        Cli::SetUp();
        // The outputs of an earlier run, which a failed run must leave as they are.
        write_file("existing.png", "an earlier image");
        write_file("existing.json", "{\"an\": \"earlier report\"}");
        write_file("existing.hits", std::string(32, 'h'));
        before_ = snapshot();
    }

    // Every file under the test directory and its bytes, except the captured
    // stdout and stderr of the runs. Only regular files are read (a named
    // pipe, opened, would wait for a writer).
    std::map<std::string, std::string> snapshot() const {
        std::map<std::string, std::string> files;
        for (const auto& e : fs::recursive_directory_iterator(dir_)) {
            const std::string name = fs::relative(e.path(), dir_).string();
            if (name.rfind("stdout_", 0) == 0 || name.rfind("stderr_", 0) == 0) continue;
            files[name] = e.is_regular_file() ? slurp(e.path())
                          : e.is_directory()  ? std::string("<folder>")
                                              : std::string("<not a regular file>");
        }
        return files;
    }
    // Nothing written, replaced or left behind since SetUp (bar files the test
    // itself wrote, listed in `inputs`).
    void expect_disk_untouched(const std::vector<std::string>& inputs = {}) const {
        std::map<std::string, std::string> now = snapshot();
        for (const std::string& n : inputs) now.erase(n);
        EXPECT_EQ(now, before_) << "the run changed the test directory";
    }
    // Writes an input file and keeps the baseline in step.
    void input(const std::string& name, const std::string& bytes) {
        write_file(name, bytes);
        before_ = snapshot();
    }
    // A directory, and a named pipe, where a file is expected (the baseline in step).
    void input_folder(const std::string& name) {
        ASSERT_TRUE(fs::create_directory(path(name))) << path(name);
        before_ = snapshot();
    }
    void input_fifo(const std::string& name) {
        ASSERT_EQ(::mkfifo(path(name).c_str(), 0644), 0) << path(name) << ": mkfifo: " << std::strerror(errno);
        before_ = snapshot();
    }
    // A ray file of one ray, for the runs whose other paths are at fault.
    void input_rays(const std::string& name) {
        canopy::write_rays(path(name), {canopy::Ray{{0.5f, 0.5f, 3.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, 1e30f}}, false);
        before_ = snapshot();
    }
    // `trace SCENE --rays RAYS --out OUT`; by default into a new hit file.
    Result trace(const std::string& scene, const std::string& rays, const std::string& out = "") {
        return run({"trace", scene, "--rays", rays, "--out", out.empty() ? path("new.hits") : out}, 30);
    }
    // A path that is not what canopy needs there: exit 2 (within the time
    // limit: nothing waited on a named pipe), one line naming `file` and saying
    // what it is, and nothing written or created.
    void expect_path_error(const Result& r, const std::string& file, const std::string& said) {
        EXPECT_FALSE(r.timed_out) << r;
        expect_input_error(r, file, {said});
        EXPECT_FALSE(fs::exists(path("new.hits"))) << "a hit file was written";
        EXPECT_FALSE(fs::exists(path("new.png"))) << "an image was written";
        expect_disk_untouched();
    }
    // `render SCENE` into the existing outputs.
    Result render(const std::string& scene, std::vector<std::string> more = {}, int timeout_s = 60,
                  const std::vector<std::string>& env = {}) {
        std::vector<std::string> args = {"render", scene, "--width", "64", "--height", "48", "--out",
                                         path("existing.png"), "--json", path("existing.json")};
        args.insert(args.end(), more.begin(), more.end());
        return run(args, timeout_s, env);
    }
    // A scene that fails to load: exit 2, one line naming the file and the
    // problem, nothing written.
    void expect_scene_error(const std::string& name, const std::vector<std::string>& words) {
        const Result r = render(path(name));
        expect_input_error(r, name, words);
        expect_disk_untouched();
    }
    // A scene that loads with warnings: exit 0, each warning a line on stderr
    // naming the file, and the render written.
    std::string expect_warned_render(const std::string& name, size_t warnings) {
        const Result r = render(path(name));
        EXPECT_EQ(r.code, 0) << r;
        EXPECT_EQ(size_t(count_lines(r.err)), warnings) << r;
        size_t at = 0;
        for (size_t i = 0; i < warnings; ++i, ++at) {
            at = r.err.find("warning: " + path(name) + ": ", at);
            EXPECT_NE(at, std::string::npos) << "warning " << i << " does not name the file\n" << r;
            if (at == std::string::npos) break;
        }
        const canopy::Image im = canopy::read_png(path("existing.png"));
        EXPECT_EQ(im.width, 64);
        return r.err + r.out;
    }

    std::map<std::string, std::string> before_;
};

// ------------------------------------------------------------- scene files

TEST_F(BadInput, MissingScene) { expect_scene_error("no_such_scene.glb", {"no such file"}); }

TEST_F(BadInput, EmptyGlbAndGltf) {
    input("empty.glb", "");
    expect_scene_error("empty.glb", {"not a glTF file"});
    input("empty.gltf", "");
    expect_scene_error("empty.gltf", {"not a glTF file"});
}

TEST_F(BadInput, TruncatedGlb) {
    const std::string glb = Gltf{}.glb();
    input("cut_header.glb", glb.substr(0, 14));
    expect_scene_error("cut_header.glb", {"truncated"});
    input("cut_body.glb", glb.substr(0, glb.size() * 3 / 5));
    expect_scene_error("cut_body.glb", {"truncated"});
    input("whole.glb", glb);  // the control: uncut, it renders
    EXPECT_EQ(render(path("whole.glb")).code, 0);
}

TEST_F(BadInput, InvalidJson) {
    input("broken.gltf", R"({"asset": {"version": "2.0"}, "nodes": [ {"mesh": 0}, )");
    expect_scene_error("broken.gltf", {"not a valid glTF file"});
    std::string deep = R"({"asset":{"version":"2.0"},"extras":)";
    for (int i = 0; i < 100000; ++i) deep += '[';
    input("deep.gltf", deep);
    expect_scene_error("deep.gltf", {"nested deeper than"});
}

TEST_F(BadInput, AccessorOfTheWrongTypeCountOrStride) {
    Gltf g;
    std::string j = g.json();
    const std::string vec3 = R"("type":"VEC3")";
    j.replace(j.find(vec3), vec3.size(), R"("type":"VEC2")");
    input("vec2.gltf", j);
    expect_scene_error("vec2.gltf", {"accessor 0 (POSITION) is VEC2, expected VEC3"});

    j = g.json();
    j.replace(j.find("5126"), 4, "5123");
    input("short.gltf", j);
    expect_scene_error("short.gltf", {"accessor 0 (POSITION) has component type 5123, expected FLOAT"});

    j = g.json();
    const std::string count = R"("count":6)";
    j.replace(j.find(count), count.size(), R"("count":60)");
    input("count.gltf", j);
    expect_scene_error("count.gltf", {"accessor 0 reads past the end of buffer view 0"});

    j = g.json();
    j.replace(j.find(count), count.size(), R"("count":4611686018427387904)");
    input("absurd.gltf", j);
    expect_scene_error("absurd.gltf", {"accessor 0", "past the end"});

    j = g.json();
    const std::string view = R"("byteOffset":0,)";
    j.replace(j.find(view), view.size(), R"("byteOffset":0,"byteStride":8,)");
    input("stride.gltf", j);
    expect_scene_error("stride.gltf", {"byteStride 8 is smaller than an element of accessor 0"});
}

TEST_F(BadInput, IndexOutOfRange) {
    Gltf g;
    g.indices = {0, 1, 2, 3, 4, 9};
    input("index.gltf", g.json());
    expect_scene_error("index.gltf", {"accessor 1: index 5 has value 9, out of range for 6 vertices"});
}

TEST_F(BadInput, NodeCycle) {
    std::string j = Gltf{}.json();
    const std::string nodes = R"("nodes":[{"mesh":0}])";
    j.replace(j.find(nodes), nodes.size(), R"("nodes":[{"mesh":0,"children":[1]},{"children":[0]}])");
    input("cycle.gltf", j);
    expect_scene_error("cycle.gltf", {"node 0 is reached more than once"});
}

TEST_F(BadInput, ZeroTriangles) {
    Gltf g;
    g.positions.resize(6);  // two vertices
    g.modes = {5};          // a triangle strip of two vertices: no triangle
    input("zero.gltf", g.json());
    expect_scene_error("zero.gltf", {"no triangles in the default scene"});
}

TEST_F(BadInput, MissingExternalBuffer) {
    Gltf g;
    g.buffer_uri = "missing_data.bin";
    input("external.gltf", g.json());
    expect_scene_error("external.gltf", {"missing_data.bin"});
}

// A NaN vertex costs only its triangles: dropped, counted in a warning, and
// the rest renders; a scene of nothing but such triangles is an error.
TEST_F(BadInput, NanVertexDropsItsTrianglesWithAWarning) {
    Gltf g;
    g.positions[4] = std::nanf("");  // vertex 1 (triangle 0); triangle 1 is sound
    input("nan.gltf", g.json());
    const std::string said = expect_warned_render("nan.gltf", 1);
    EXPECT_NE(said.find("mesh 0 primitive 0: 1 of 2 triangles dropped"), std::string::npos) << said;
    EXPECT_NE(said.find("1 triangles"), std::string::npos) << said;
    g.positions[13] = std::numeric_limits<float>::infinity();  // now triangle 1 too
    input("all_nan.gltf", g.json());
    expect_scene_error("all_nan.gltf", {"no usable triangles in the default scene (all 2 have a NaN"});
}

TEST_F(BadInput, PointsAndLinesAreSkippedWithAWarning) {
    Gltf g;
    g.modes = {0, 4, 1, 3};  // POINTS, TRIANGLES, LINES, LINE_STRIP
    input("modes.gltf", g.json());
    const std::string said = expect_warned_render("modes.gltf", 3);
    EXPECT_NE(said.find("mesh 0 primitive 0 is POINTS, skipped"), std::string::npos) << said;
    EXPECT_NE(said.find("mesh 0 primitive 2 is LINES, skipped"), std::string::npos) << said;
    EXPECT_NE(said.find("mesh 0 primitive 3 is LINE_STRIP, skipped"), std::string::npos) << said;
    EXPECT_NE(said.find("2 triangles"), std::string::npos) << said;
}

TEST_F(BadInput, MissingTexturesWarn) {
    Gltf g;
    g.primitive_extra = R"(,"material":0)";
    g.extra = R"(,"images":[{"uri":"no_such_texture.png"}],"textures":[{"source":0}],)"
              R"("materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0}},"normalTexture":{"index":3}}])";
    input("textures.gltf", g.json());
    const std::string said = expect_warned_render("textures.gltf", 3);
    EXPECT_NE(said.find("no_such_texture.png"), std::string::npos) << said;
    EXPECT_NE(said.find("material 0 normalTexture refers to texture 3, which does not exist"), std::string::npos) << said;
}

// ------------------------------------------------------------- ray files

TEST_F(BadInput, RayFileOfTheWrongSize) {
    input("odd.rays", std::string(32 * 3 + 5, '\0'));
    const Result r = run({"trace", "builtin", "--rays", path("odd.rays"), "--out", path("existing.hits")});
    expect_input_error(r, "odd.rays", {"size 101 bytes is not a multiple of 32"});
    expect_disk_untouched();
}

// ------------------------------------------------------------- outputs

TEST_F(BadInput, OutputIntoAMissingFolderOrOntoAFolder) {
    Result r = run({"render", "--out", path("no_such_folder/x.png")});
    expect_input_error(r, "no_such_folder/x.png", {"does not exist"});
    r = run({"render", "--out", dir_.string()});
    expect_input_error(r, dir_.string(), {"is a directory"});
    r = run({"render", "--out", path("ok.png"), "--json", path("no_such_folder/x.json")});
    expect_input_error(r, "no_such_folder/x.json", {"does not exist"});
    r = run({"trace", "builtin", "--rays", path("existing.hits"), "--out", path("no_such_folder/h")});
    expect_input_error(r, "no_such_folder/h", {"does not exist"});
    expect_disk_untouched();
}

// A write that fails half-way (here: the file-size limit, as a full disk
// would) leaves the earlier file as it was, and no temporary beside it.
TEST_F(BadInput, FailedWriteKeepsTheEarlierFile) {
    const std::string limited = "trap '' XFSZ; ulimit -f 4; exec \"$0\" \"$@\"";  // 4 KiB per file
    Result r = run_program({"/bin/bash", "-c", limited, CANOPY_BINARY, "render", "--width", "256", "--height", "256",
                            "--out", path("existing.png")});
    EXPECT_EQ(r.code, 2) << r;
    EXPECT_NE(r.err.find(path("existing.png") + ": cannot write (write: File too large)"), std::string::npos) << r;
    std::vector<canopy::Ray> rays(1000, canopy::Ray{{0.5f, 0.5f, 3.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, 1e30f});
    canopy::write_rays(path("many.rays"), rays, false);
    before_ = snapshot();
    r = run_program({"/bin/bash", "-c", limited, CANOPY_BINARY, "trace", "builtin", "--rays", path("many.rays"),
                     "--out", path("existing.hits"), "--accel", "embree"});
    EXPECT_EQ(r.code, 2) << r;
    EXPECT_NE(r.err.find(path("existing.hits") + ": cannot write"), std::string::npos) << r;
    expect_disk_untouched();
}

// ------------------------------------------------------------- paths that are not regular files

// A directory, a named pipe or an unreadable file where canopy reads a file,
// and a directory or a named pipe where it writes one (or where the folder of
// an output should be), is found before the file is opened and before any
// work: canopy never opens a named pipe, which would wait for a writer.

TEST_F(BadInput, RayFileThatIsADirectory) {
    input_folder("rays");
    expect_path_error(trace("builtin", path("rays")), path("rays"), "is a directory, not a ray file");
}

TEST_F(BadInput, RayFileThatIsANamedPipe) {
    input_fifo("rays.fifo");
    expect_path_error(trace("builtin", path("rays.fifo")), path("rays.fifo"),
                      "is a named pipe (FIFO), not a regular file");
}

TEST_F(BadInput, UnreadableRayFile) {
    input_rays("locked.rays");
    fs::permissions(path("locked.rays"), fs::perms::none);
    if (::access(path("locked.rays").c_str(), R_OK) == 0)
        GTEST_SKIP() << "this process reads files without read permission (it runs as root, or with "
                        "CAP_DAC_OVERRIDE), so a file's permission bits cannot make it unreadable here";
    before_ = snapshot();
    expect_path_error(trace("builtin", path("locked.rays")), path("locked.rays"), "cannot be read (permission denied)");
}

TEST_F(BadInput, RenderSceneThatIsADirectory) {
    input_folder("scene.glb");
    expect_path_error(render(path("scene.glb")), path("scene.glb"), "is a directory, not a glTF file");
}

TEST_F(BadInput, RenderSceneThatIsANamedPipe) {
    input_fifo("scene.glb");
    expect_path_error(render(path("scene.glb")), path("scene.glb"), "is a named pipe (FIFO), not a regular file");
}

TEST_F(BadInput, TraceSceneThatIsADirectory) {
    input_rays("one.rays");
    input_folder("scene.glb");
    expect_path_error(trace(path("scene.glb"), path("one.rays")), path("scene.glb"), "is a directory, not a glTF file");
}

TEST_F(BadInput, TraceSceneThatIsANamedPipe) {
    input_rays("one.rays");
    input_fifo("scene.glb");
    expect_path_error(trace(path("scene.glb"), path("one.rays")), path("scene.glb"),
                      "is a named pipe (FIFO), not a regular file");
}

// stats, bench and view read their scene alike (bench every scene before its first).
TEST_F(BadInput, StatsBenchAndViewSceneThatIsADirectoryOrANamedPipe) {
    input_folder("folder.glb");
    input_fifo("pipe.glb");
    for (const char* command : {"stats", "bench", "view"}) {
        SCOPED_TRACE(command);
        expect_path_error(run({command, path("folder.glb")}, 30), path("folder.glb"), "is a directory, not a glTF file");
        expect_path_error(run({command, path("pipe.glb")}, 30), path("pipe.glb"),
                          "is a named pipe (FIFO), not a regular file");
    }
    expect_path_error(run({"bench", "builtin", path("pipe.glb")}, 30), path("pipe.glb"),
                      "is a named pipe (FIFO), not a regular file");
}

TEST_F(BadInput, OutputThatIsADirectory) {
    input_folder("image.png");
    expect_path_error(run({"render", "--out", path("image.png")}), path("image.png"), "is a directory, not a PNG file");
}

TEST_F(BadInput, JsonThatIsADirectory) {
    input_folder("report.json");
    expect_path_error(run({"render", "--out", path("new.png"), "--json", path("report.json")}), path("report.json"),
                      "is a directory, not a JSON file");
}

TEST_F(BadInput, JsonInsideARegularFile) {
    input("plain.txt", "a file, not a folder");
    expect_path_error(run({"render", "--out", path("new.png"), "--json", path("plain.txt/report.json")}),
                      path("plain.txt/report.json"), path("plain.txt") + " is a regular file, not a directory");
}

TEST_F(BadInput, SavedRaysInsideARegularFile) {
    input("plain.txt", "a file, not a folder");
    expect_path_error(run({"render", "--out", path("new.png"), "--save-rays", path("plain.txt/rays")}),
                      path("plain.txt/rays"), path("plain.txt") + " is a regular file, not a directory");
}

TEST_F(BadInput, SavedRaysOntoARegularFile) {
    input("plain.txt", "a file, not a folder");
    expect_path_error(run({"render", "--out", path("new.png"), "--save-rays", path("plain.txt")}), path("plain.txt"),
                      "is a regular file, not a directory");
}

TEST_F(BadInput, JsonInsideANamedPipe) {
    input_fifo("pipe");
    expect_path_error(run({"render", "--out", path("new.png"), "--json", path("pipe/report.json")}),
                      path("pipe/report.json"), path("pipe") + " is a named pipe (FIFO), not a directory");
}

TEST_F(BadInput, HitFileThatIsANamedPipe) {
    input_rays("one.rays");
    input_fifo("hits.fifo");
    expect_path_error(trace("builtin", path("one.rays"), path("hits.fifo")), path("hits.fifo"),
                      "is a named pipe (FIFO), not a regular file");
}

TEST_F(BadInput, ImageThatIsANamedPipe) {
    input_fifo("image.fifo");
    expect_path_error(run({"render", "--out", path("image.fifo")}), path("image.fifo"),
                      "is a named pipe (FIFO), not a regular file");
}

// ------------------------------------------------------------- Vulkan faults

TEST_F(BadInput, NoVulkanDriver) {
    const Result r = render("builtin", {}, 60, {"VK_ICD_FILENAMES=/nonexistent/icd.json", "VK_DRIVER_FILES=/nonexistent/icd.json"});
    EXPECT_EQ(r.code, 3) << r;
    EXPECT_EQ(count_lines(r.err), 1) << r;
    EXPECT_NE(r.err.find("no Vulkan driver found"), std::string::npos) << r;
    expect_disk_untouched();
}

TEST_F(BadInput, DeviceOutOfRange) {
    const Result r = render("builtin", {"--device", "99"});
    expect_input_error(r, "--device 99", {"Vulkan device(s) present"});
    expect_disk_untouched();
}

// A device that stops answering (here: a timeout shorter than any render) is
// reported, and the process ends at once rather than waiting on it.
TEST_F(BadInput, HungDevice) {
    const Result r = render("builtin", {}, 60, {"CANOPY_GPU_TIMEOUT_S=0.000001"});
    EXPECT_FALSE(r.timed_out) << r;
    EXPECT_EQ(r.code, 3) << r;
    EXPECT_EQ(r.signal, 0) << r;
    EXPECT_NE(r.err.find("the device did not finish its work within 1e-06 s (CANOPY_GPU_TIMEOUT_S)"), std::string::npos)
        << r;
    expect_disk_untouched();
    const Result bad = render("builtin", {}, 60, {"CANOPY_GPU_TIMEOUT_S=soon"});
    EXPECT_EQ(bad.code, 3) << bad;
    EXPECT_NE(bad.err.find("CANOPY_GPU_TIMEOUT_S=soon: expected a positive number of seconds"), std::string::npos) << bad;
}

}  // namespace
