// Tests for canopy::load_gltf: models are built in code with tinygltf, written
// to a temporary directory as .gltf (embedded or external buffers) or .glb,
// loaded back, and compared with world positions computed here independently
// (plain arithmetic, not the loader's glm code path).
#include <tiny_gltf.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <unistd.h>

#include <glm/glm.hpp>

#include "scene/scene.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace {

constexpr double kTol = 1e-5;

// ---------------------------------------------------------------- transforms
// An affine map x -> M x + t, in double, built and applied by hand.
struct Xf {
    double m[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};  // m[row][col]
    double t[3] = {0, 0, 0};

    std::array<double, 3> point(const std::array<double, 3>& p) const {
        std::array<double, 3> r{};
        for (int i = 0; i < 3; ++i) r[i] = m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + t[i];
        return r;
    }
    std::array<double, 3> dir(const std::array<double, 3>& p) const {
        std::array<double, 3> r{};
        for (int i = 0; i < 3; ++i) r[i] = m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2];
        return r;
    }
};

// a then b: (a * b)(x) = a(b(x))
Xf compose(const Xf& a, const Xf& b) {
    Xf r;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            r.m[i][j] = 0;
            for (int k = 0; k < 3; ++k) r.m[i][j] += a.m[i][k] * b.m[k][j];
        }
        r.t[i] = a.t[i];
        for (int k = 0; k < 3; ++k) r.t[i] += a.m[i][k] * b.t[k];
    }
    return r;
}

// Unit quaternion (x, y, z, w) for a rotation of `angle` about `axis`.
std::vector<double> axis_angle(double ax, double ay, double az, double angle) {
    double n = std::sqrt(ax * ax + ay * ay + az * az);
    double s = std::sin(angle / 2) / n;
    return {ax * s, ay * s, az * s, std::cos(angle / 2)};
}

// T * R * S, with the rotation matrix from the textbook quaternion formula.
Xf trs(const std::vector<double>& t, const std::vector<double>& q, const std::vector<double>& s) {
    Xf r;
    double x = q[0], y = q[1], z = q[2], w = q[3];
    double R[3][3] = {
        {1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
        {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
        {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)},
    };
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) r.m[i][j] = R[i][j] * s[size_t(j)];
        r.t[i] = t[size_t(i)];
    }
    return r;
}

// From 16 column-major values (glTF node.matrix), affine part only.
Xf from_column_major(const std::vector<double>& c) {
    Xf r;
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row) r.m[row][col] = c[size_t(col * 4 + row)];
    for (int row = 0; row < 3; ++row) r.t[row] = c[size_t(12 + row)];
    return r;
}

std::array<double, 3> normalized(std::array<double, 3> v) {
    double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    return {v[0] / n, v[1] / n, v[2] / n};
}

void expect_vec(const glm::vec3& got, const std::array<double, 3>& want, const std::string& what) {
    EXPECT_NEAR(got.x, want[0], kTol) << what;
    EXPECT_NEAR(got.y, want[1], kTol) << what;
    EXPECT_NEAR(got.z, want[2], kTol) << what;
}

void expect_tri(const canopy::Triangle& got, const Xf& xf, const std::array<std::array<double, 3>, 3>& local,
                const std::string& what) {
    for (int k = 0; k < 3; ++k) expect_vec(got.v[k], xf.point(local[size_t(k)]), what + " vertex " + std::to_string(k));
}

using Tri = std::array<std::array<double, 3>, 3>;

// ---------------------------------------------------------------- model builder
struct Builder {
    tinygltf::Model model;

    Builder() {
        model.asset.version = "2.0";
        model.asset.generator = "canopy test";
        model.buffers.emplace_back();
    }

    void append(const void* data, size_t n) {
        auto& buf = model.buffers[0].data;
        while (buf.size() % 4) buf.push_back(0);
        const auto* p = static_cast<const unsigned char*>(data);
        buf.insert(buf.end(), p, p + n);
    }

    int view(const void* data, size_t n, int target, size_t stride = 0) {
        auto& buf = model.buffers[0].data;
        while (buf.size() % 4) buf.push_back(0);
        tinygltf::BufferView v;
        v.buffer = 0;
        v.byteOffset = buf.size();
        v.byteLength = n;
        v.byteStride = stride;
        v.target = target;
        append(data, n);
        model.bufferViews.push_back(v);
        return int(model.bufferViews.size() - 1);
    }

    int accessor(int view, int ctype, int type, size_t count, size_t offset = 0) {
        tinygltf::Accessor a;
        a.bufferView = view;
        a.componentType = ctype;
        a.type = type;
        a.count = count;
        a.byteOffset = offset;
        model.accessors.push_back(a);
        return int(model.accessors.size() - 1);
    }

    int positions(const std::vector<std::array<float, 3>>& p) {
        int v = view(p.data(), p.size() * 12, TINYGLTF_TARGET_ARRAY_BUFFER);
        int a = accessor(v, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, p.size());
        auto& acc = model.accessors[size_t(a)];
        acc.minValues = {1e30, 1e30, 1e30};
        acc.maxValues = {-1e30, -1e30, -1e30};
        for (const auto& q : p)
            for (int k = 0; k < 3; ++k) {
                acc.minValues[size_t(k)] = std::min(acc.minValues[size_t(k)], double(q[size_t(k)]));
                acc.maxValues[size_t(k)] = std::max(acc.maxValues[size_t(k)], double(q[size_t(k)]));
            }
        return a;
    }
    // Positions from the local triangles, non-indexed.
    int positions(const std::vector<Tri>& tris) {
        std::vector<std::array<float, 3>> p;
        for (const Tri& t : tris)
            for (const auto& v : t) p.push_back({float(v[0]), float(v[1]), float(v[2])});
        return positions(p);
    }

    int indices16(const std::vector<uint16_t>& idx) {
        int v = view(idx.data(), idx.size() * 2, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
        return accessor(v, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_SCALAR, idx.size());
    }
    int indices32(const std::vector<uint32_t>& idx) {
        int v = view(idx.data(), idx.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
        return accessor(v, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, idx.size());
    }

    static tinygltf::Primitive prim(int pos, int indices = -1, int material = -1, int mode = TINYGLTF_MODE_TRIANGLES) {
        tinygltf::Primitive p;
        p.attributes["POSITION"] = pos;
        p.indices = indices;
        p.material = material;
        p.mode = mode;
        return p;
    }

    int mesh(const std::vector<tinygltf::Primitive>& prims) {
        tinygltf::Mesh m;
        m.primitives = prims;
        model.meshes.push_back(m);
        return int(model.meshes.size() - 1);
    }

    int node(int mesh = -1, const std::vector<int>& children = {}) {
        tinygltf::Node n;
        n.mesh = mesh;
        n.children = children;
        model.nodes.push_back(n);
        return int(model.nodes.size() - 1);
    }

    void scene(const std::vector<int>& roots) {
        tinygltf::Scene s;
        s.nodes = roots;
        model.scenes.push_back(s);
        model.defaultScene = 0;
    }
};

enum class Format { EmbeddedGltf, ExternalBin, Glb };

class GltfLoaderTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = canopy::test::fresh_test_dir("canopy_gltf");
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(dir_, ec);
    }

    fs::path write(Builder& b, const std::string& name, Format format = Format::EmbeddedGltf) {
        fs::path p = dir_ / name;
        tinygltf::TinyGLTF gltf;
        if (format == Format::ExternalBin) b.model.buffers[0].uri = fs::path(name).stem().string() + "_data.bin";
        else b.model.buffers[0].uri.clear();
        const bool embed = format == Format::EmbeddedGltf;
        const bool binary = format == Format::Glb;
        EXPECT_TRUE(gltf.WriteGltfSceneToFile(&b.model, p.string(), true, embed, true, binary)) << p;
        return p;
    }

    fs::path write_text(const std::string& name, const std::string& text) {
        fs::path p = dir_ / name;
        std::ofstream(p, std::ios::binary) << text;
        return p;
    }

    // Loads `p`, expecting an InputError whose one-line message names the file
    // and contains `needle`.
    void expect_error(const fs::path& p, const std::string& needle) {
        try {
            canopy::Scene s = canopy::load_gltf(p);
            ADD_FAILURE() << "loaded " << p << " without error (" << s.soup.size() << " triangles)";
        } catch (const canopy::InputError& e) {
            std::string msg = e.what();
            EXPECT_NE(msg.find(p.filename().string()), std::string::npos) << msg;
            EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
            EXPECT_EQ(msg.find('\r'), std::string::npos) << msg;
            EXPECT_NE(msg.find(needle), std::string::npos) << "message: " << msg << "\nexpected to contain: " << needle;
        } catch (const std::exception& e) {
            ADD_FAILURE() << "wrong exception type: " << e.what();
        }
    }

    fs::path dir_;
};

const Tri kTriA = {{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}};
const Tri kTriB = {{{1, 2, 3}, {-1, 0.5, 2}, {0.25, -3, 1}}};
const Tri kTriC = {{{-2, -2, 0.5}, {3, 1, -1}, {0, 4, 2}}};

// A single-node model with one indexed/non-indexed triangle primitive.
Builder one_mesh(const std::vector<Tri>& tris, int index_bits) {
    Builder b;
    int prim;
    if (index_bits == 0) {
        prim = b.mesh({Builder::prim(b.positions(tris))});
    } else {
        // Shared vertex list in reverse order, indices pick them back out.
        std::vector<std::array<float, 3>> verts;
        std::vector<uint32_t> idx;
        for (const Tri& t : tris)
            for (const auto& v : t) verts.insert(verts.begin(), {float(v[0]), float(v[1]), float(v[2])});
        for (size_t i = 0; i < tris.size() * 3; ++i) idx.push_back(uint32_t(verts.size() - 1 - i));
        int pos = b.positions(verts);
        int ind = index_bits == 16 ? b.indices16(std::vector<uint16_t>(idx.begin(), idx.end())) : b.indices32(idx);
        prim = b.mesh({Builder::prim(pos, ind)});
    }
    b.scene({b.node(prim)});
    return b;
}

void expect_identity_tris(const canopy::Scene& s, const std::vector<Tri>& tris) {
    ASSERT_EQ(s.soup.size(), tris.size());
    ASSERT_EQ(s.soup.material.size(), tris.size());
    Xf id;
    for (size_t i = 0; i < tris.size(); ++i) expect_tri(s.soup.triangles[i], id, tris[i], "triangle " + std::to_string(i));
}

// ---------------------------------------------------------------- formats

TEST_F(GltfLoaderTest, EmbeddedBufferNonIndexed) {
    Builder b = one_mesh({kTriA, kTriB}, 0);
    fs::path p = write(b, "embedded.gltf", Format::EmbeddedGltf);
    std::ifstream in(p);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_NE(text.find("data:application/octet-stream;base64,"), std::string::npos) << "buffer not embedded";
    canopy::Scene s = canopy::load_gltf(p);
    expect_identity_tris(s, {kTriA, kTriB});
    EXPECT_EQ(s.name, p.string());
    ASSERT_EQ(s.materials.size(), 1u);  // just the default
    EXPECT_EQ(s.soup.material[0], 0u);
    EXPECT_FALSE(s.camera.has_value());
}

TEST_F(GltfLoaderTest, ExternalBinUint16) {
    Builder b = one_mesh({kTriB, kTriC, kTriA}, 16);
    fs::path p = write(b, "external.gltf", Format::ExternalBin);
    ASSERT_TRUE(fs::exists(dir_ / "external_data.bin")) << "no external .bin written";
    canopy::Scene s = canopy::load_gltf(p);
    expect_identity_tris(s, {kTriB, kTriC, kTriA});
}

TEST_F(GltfLoaderTest, ExternalBinMissing) {
    Builder b = one_mesh({kTriA}, 16);
    fs::path p = write(b, "nobin.gltf", Format::ExternalBin);
    fs::remove(dir_ / "nobin_data.bin");
    expect_error(p, "nobin.gltf: ");
}

TEST_F(GltfLoaderTest, GlbUint32) {
    Builder b = one_mesh({kTriC, kTriA}, 32);
    fs::path p = write(b, "binary.glb", Format::Glb);
    {
        std::ifstream in(p, std::ios::binary);
        char magic[4] = {};
        in.read(magic, 4);
        ASSERT_EQ(std::string(magic, 4), "glTF");
    }
    canopy::Scene s = canopy::load_gltf(p);
    expect_identity_tris(s, {kTriC, kTriA});
}

TEST_F(GltfLoaderTest, GlbDetectedByMagicWithOtherExtension) {
    Builder b = one_mesh({kTriB}, 32);
    fs::path glb = write(b, "binary.glb", Format::Glb);
    fs::path other = dir_ / "binary_renamed.gltf";
    fs::copy_file(glb, other);
    expect_identity_tris(canopy::load_gltf(other), {kTriB});
}

TEST_F(GltfLoaderTest, ByteStrideInterleaved) {
    // Positions interleaved with a dummy float4 per vertex: stride 28 bytes, offset 0.
    Builder b;
    std::vector<float> data;
    for (const auto& v : kTriC) {
        data.insert(data.end(), {float(v[0]), float(v[1]), float(v[2]), 9.f, 9.f, 9.f, 9.f});
    }
    int view = b.view(data.data(), data.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER, 28);
    int pos = b.accessor(view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 3);
    b.scene({b.node(b.mesh({Builder::prim(pos)}))});
    expect_identity_tris(canopy::load_gltf(write(b, "stride.gltf")), {kTriC});
}

TEST_F(GltfLoaderTest, StripAndFan) {
    Builder b;
    std::vector<std::array<float, 3>> v = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 2, 0}};
    int pos = b.positions(v);
    int fan_idx = b.indices16({0, 1, 2, 3, 4});
    b.scene({b.node(b.mesh({Builder::prim(pos, -1, -1, TINYGLTF_MODE_TRIANGLE_STRIP),
                            Builder::prim(pos, fan_idx, -1, TINYGLTF_MODE_TRIANGLE_FAN),
                            Builder::prim(pos, -1, -1, TINYGLTF_MODE_LINE_STRIP)}))});
    canopy::Scene s = canopy::load_gltf(write(b, "strip.gltf"));
    const std::vector<std::array<int, 3>> want = {{0, 1, 2}, {1, 3, 2}, {2, 3, 4},   // strip
                                                  {0, 1, 2}, {0, 2, 3}, {0, 3, 4}};  // fan
    ASSERT_EQ(s.soup.size(), want.size());
    for (size_t t = 0; t < want.size(); ++t)
        for (int k = 0; k < 3; ++k) {
            const auto& w = v[size_t(want[t][size_t(k)])];
            expect_vec(s.soup.triangles[t].v[k], {w[0], w[1], w[2]}, "triangle " + std::to_string(t));
        }
}

// ---------------------------------------------------------------- hierarchy

TEST_F(GltfLoaderTest, HierarchyTransformsAndTriangleOrder) {
    // Node indices deliberately differ from the traversal order.
    //   scene roots: [2, 4]
    //   node 2 (TRS, mesh 0 with two primitives), children [0, 3]
    //     node 0 (matrix, mesh 1), children [1]
    //       node 1 (TRS translation+scale, mesh 2)
    //     node 3 (TRS rotation only, mesh 3)
    //   node 4 (no transform, mesh 4)
    // Expected triangle order: mesh0.prim0, mesh0.prim1 (2 tris), mesh1, mesh2, mesh3, mesh4.
    const Tri t0 = kTriA, t1a = kTriB, t1b = kTriC;
    const Tri t2 = {{{0.5, 0.5, 0.5}, {1.5, 0.5, 0.5}, {0.5, 1.5, -0.5}}};
    const Tri t3 = {{{-1, 0, 0}, {0, -1, 0}, {0, 0, -1}}};
    const Tri t4 = {{{2, 0, 1}, {0, 2, 1}, {1, 1, 3}}};
    const Tri t5 = {{{7, 7, 7}, {8, 7, 7}, {7, 8, 7}}};

    Builder b;
    int m0 = b.mesh({Builder::prim(b.positions({t0})), Builder::prim(b.positions({t1a, t1b}))});
    int m1 = b.mesh({Builder::prim(b.positions({t2}))});
    int m2 = b.mesh({Builder::prim(b.positions({t3}))});
    int m3 = b.mesh({Builder::prim(b.positions({t4}))});
    int m4 = b.mesh({Builder::prim(b.positions({t5}))});

    const std::vector<double> a_t = {1, -2, 0.5}, a_r = axis_angle(1, 2, 3, 0.7), a_s = {2, 0.5, 3};
    const std::vector<double> b_m = {0, 1, 0, 0,  -1, 0, 0, 0,  0.5, 0, 2, 0,  5, -1, 0.5, 1};
    const std::vector<double> d_t = {0.25, -4, 1}, d_s = {1.5, 1.5, 0.5};
    const std::vector<double> c_r = axis_angle(1, 0, 0, 0.78539816339744831);

    b.model.nodes.resize(5);
    auto& n0 = b.model.nodes[0];
    n0.mesh = m1;
    n0.matrix = b_m;
    n0.children = {1};
    auto& n1 = b.model.nodes[1];
    n1.mesh = m2;
    n1.translation = d_t;
    n1.scale = d_s;
    auto& n2 = b.model.nodes[2];
    n2.mesh = m0;
    n2.translation = a_t;
    n2.rotation = a_r;
    n2.scale = a_s;
    n2.children = {0, 3};
    auto& n3 = b.model.nodes[3];
    n3.mesh = m3;
    n3.rotation = c_r;
    b.model.nodes[4].mesh = m4;
    b.scene({2, 4});

    const Xf A = trs(a_t, a_r, a_s);
    const Xf B = compose(A, from_column_major(b_m));
    const Xf D = compose(B, trs(d_t, {0, 0, 0, 1}, d_s));
    const Xf C = compose(A, trs({0, 0, 0}, c_r, {1, 1, 1}));
    const Xf I;

    for (Format f : {Format::EmbeddedGltf, Format::ExternalBin, Format::Glb}) {
        const char* name = f == Format::Glb ? "tree.glb" : f == Format::ExternalBin ? "tree_ext.gltf" : "tree.gltf";
        canopy::Scene s = canopy::load_gltf(write(b, name, f));
        ASSERT_EQ(s.soup.size(), 7u) << name;
        expect_tri(s.soup.triangles[0], A, t0, std::string(name) + " tri 0 (node 2 prim 0)");
        expect_tri(s.soup.triangles[1], A, t1a, std::string(name) + " tri 1 (node 2 prim 1)");
        expect_tri(s.soup.triangles[2], A, t1b, std::string(name) + " tri 2 (node 2 prim 1)");
        expect_tri(s.soup.triangles[3], B, t2, std::string(name) + " tri 3 (node 0, matrix)");
        expect_tri(s.soup.triangles[4], D, t3, std::string(name) + " tri 4 (node 1, under node 0)");
        expect_tri(s.soup.triangles[5], C, t4, std::string(name) + " tri 5 (node 3)");
        expect_tri(s.soup.triangles[6], I, t5, std::string(name) + " tri 6 (node 4, second root)");
    }
}

TEST_F(GltfLoaderTest, SecondRootAfterFirstSubtree) {
    Builder b;
    int m0 = b.mesh({Builder::prim(b.positions({kTriA}))});
    int m1 = b.mesh({Builder::prim(b.positions({kTriB}))});
    int m2 = b.mesh({Builder::prim(b.positions({kTriC}))});
    int leaf = b.node(m1);
    int root1 = b.node(m0, {leaf});
    int root2 = b.node(m2);
    b.model.nodes[size_t(root2)].translation = {10, 0, 0};
    b.scene({root2, root1});  // listed order, not index order
    canopy::Scene s = canopy::load_gltf(write(b, "roots.gltf"));
    ASSERT_EQ(s.soup.size(), 3u);
    Xf t;
    t.t[0] = 10;
    expect_tri(s.soup.triangles[0], t, kTriC, "root2");
    expect_tri(s.soup.triangles[1], Xf{}, kTriA, "root1");
    expect_tri(s.soup.triangles[2], Xf{}, kTriB, "leaf");
}

TEST_F(GltfLoaderTest, DefaultSceneSelection) {
    Builder b;
    int n0 = b.node(b.mesh({Builder::prim(b.positions({kTriA}))}));
    int n1 = b.node(b.mesh({Builder::prim(b.positions({kTriB, kTriC}))}));
    b.scene({n0});
    b.scene({n1});
    b.model.defaultScene = 1;
    expect_identity_tris(canopy::load_gltf(write(b, "scene1.gltf")), {kTriB, kTriC});
    b.model.defaultScene = -1;  // none marked: scene 0
    expect_identity_tris(canopy::load_gltf(write(b, "scene0.gltf")), {kTriA});
}

// ---------------------------------------------------------------- materials, camera

TEST_F(GltfLoaderTest, MaterialsAndDefault) {
    Builder b;
    tinygltf::Material red;
    red.name = "red";
    red.pbrMetallicRoughness.baseColorFactor = {1.0, 0.0, 0.0, 0.5};
    red.pbrMetallicRoughness.metallicFactor = 0.25;
    red.pbrMetallicRoughness.roughnessFactor = 0.75;
    red.emissiveFactor = {0.1, 0.2, 0.3};
    tinygltf::Value::Object strength;
    strength["emissiveStrength"] = tinygltf::Value(4.0);
    red.extensions["KHR_materials_emissive_strength"] = tinygltf::Value(strength);
    b.model.extensionsUsed.push_back("KHR_materials_emissive_strength");
    tinygltf::Material blue;
    blue.name = "blue";
    blue.pbrMetallicRoughness.baseColorFactor = {0.0, 0.0, 1.0, 1.0};
    b.model.materials = {red, blue};

    int pa = b.positions({kTriA});
    int pb = b.positions({kTriB, kTriC});
    b.scene({b.node(b.mesh({Builder::prim(pa, -1, 1), Builder::prim(pb, -1, -1), Builder::prim(pa, -1, 0)}))});
    canopy::Scene s = canopy::load_gltf(write(b, "materials.glb", Format::Glb));

    ASSERT_EQ(s.materials.size(), 3u);
    EXPECT_EQ(s.materials[0].name, "red");
    EXPECT_NEAR(s.materials[0].base_color.r, 1.0, kTol);
    EXPECT_NEAR(s.materials[0].base_color.g, 0.0, kTol);
    EXPECT_NEAR(s.materials[0].base_color.a, 0.5, kTol);
    EXPECT_NEAR(s.materials[0].metallic, 0.25, kTol);
    EXPECT_NEAR(s.materials[0].roughness, 0.75, kTol);
    expect_vec(s.materials[0].emissive, {0.4, 0.8, 1.2}, "red emissive * strength");
    EXPECT_EQ(s.materials[1].name, "blue");
    EXPECT_NEAR(s.materials[1].base_color.b, 1.0, kTol);
    EXPECT_NEAR(s.materials[1].base_color.r, 0.0, kTol);
    EXPECT_NEAR(s.materials[1].metallic, 1.0, kTol);  // glTF default
    expect_vec(s.materials[1].emissive, {0, 0, 0}, "blue emissive");
    // the appended default
    EXPECT_NEAR(s.materials[2].base_color.r, 0.8, kTol);
    EXPECT_NEAR(s.materials[2].base_color.g, 0.8, kTol);
    EXPECT_NEAR(s.materials[2].base_color.b, 0.8, kTol);

    ASSERT_EQ(s.soup.material.size(), 4u);
    EXPECT_EQ(s.soup.material[0], 1u);
    EXPECT_EQ(s.soup.material[1], 2u);
    EXPECT_EQ(s.soup.material[2], 2u);
    EXPECT_EQ(s.soup.material[3], 0u);
}

TEST_F(GltfLoaderTest, CameraFromNestedNode) {
    Builder b;
    tinygltf::Camera ortho;
    ortho.type = "orthographic";
    ortho.orthographic.xmag = ortho.orthographic.ymag = 1;
    ortho.orthographic.znear = 0.1;
    ortho.orthographic.zfar = 10;
    tinygltf::Camera persp;
    persp.type = "perspective";
    persp.perspective.yfov = 0.6;
    persp.perspective.znear = 0.01;
    tinygltf::Camera persp2 = persp;
    persp2.perspective.yfov = 1.2;
    b.model.cameras = {ortho, persp, persp2};

    int mesh = b.mesh({Builder::prim(b.positions({kTriA}))});
    // root (mesh, TRS) -> [ortho node, persp node -> [persp2 node]]
    int leaf2 = b.node();
    b.model.nodes[size_t(leaf2)].camera = 2;
    int cam_node = b.node(-1, {leaf2});
    b.model.nodes[size_t(cam_node)].camera = 1;
    int ortho_node = b.node();
    b.model.nodes[size_t(ortho_node)].camera = 0;
    int root = b.node(mesh, {ortho_node, cam_node});

    const std::vector<double> r_t = {1, 2, 3}, r_r = axis_angle(0, 1, 0, 1.5707963267948966), r_s = {2, 2, 2};
    const std::vector<double> c_t = {0, 1, 0.5}, c_r = axis_angle(1, 1, 0, 0.4);
    b.model.nodes[size_t(root)].translation = r_t;
    b.model.nodes[size_t(root)].rotation = r_r;
    b.model.nodes[size_t(root)].scale = r_s;
    b.model.nodes[size_t(cam_node)].translation = c_t;
    b.model.nodes[size_t(cam_node)].rotation = c_r;
    b.scene({root});

    canopy::Scene s = canopy::load_gltf(write(b, "camera.gltf"));
    ASSERT_TRUE(s.camera.has_value());
    const Xf world = compose(trs(r_t, r_r, r_s), trs(c_t, c_r, {1, 1, 1}));
    expect_vec(s.camera->eye, world.point({0, 0, 0}), "eye");
    expect_vec(s.camera->forward, normalized(world.dir({0, 0, -1})), "forward");
    expect_vec(s.camera->up, normalized(world.dir({0, 1, 0})), "up");
    EXPECT_NEAR(s.camera->yfov, 0.6, kTol);
    EXPECT_NEAR(glm::dot(s.camera->forward, s.camera->up), 0.0, kTol);
}

TEST_F(GltfLoaderTest, OrthographicCameraOnlyGivesNoCamera) {
    Builder b = one_mesh({kTriA}, 0);
    tinygltf::Camera ortho;
    ortho.type = "orthographic";
    ortho.orthographic.xmag = ortho.orthographic.ymag = 1;
    ortho.orthographic.znear = 0.1;
    ortho.orthographic.zfar = 10;
    b.model.cameras = {ortho};
    b.model.nodes[0].camera = 0;
    EXPECT_FALSE(canopy::load_gltf(write(b, "ortho.gltf")).camera.has_value());
}

// ---------------------------------------------------------------- errors

TEST_F(GltfLoaderTest, ErrorMissingFile) {
    expect_error(dir_ / "does_not_exist.gltf", "no such file");
}

TEST_F(GltfLoaderTest, ErrorNotGltf) {
    const std::string junk = "this is not a glTF file\nsecond line {[ \n\x01\x02\x03 binary junk";
    expect_error(write_text("junk.gltf", junk), "not a glTF file");
    expect_error(write_text("junk.glb", junk), "not a glTF file");
    expect_error(write_text("brokenjson.gltf", "{ \"asset\": { \"version\": \"2.0\" }, \n \"nodes\": [ "),
                 "not a valid glTF file");
}

TEST_F(GltfLoaderTest, ErrorOnlyPoints) {
    Builder b;
    int pos = b.positions({kTriA, kTriB});
    b.scene({b.node(b.mesh({Builder::prim(pos, -1, -1, TINYGLTF_MODE_POINTS)}))});
    expect_error(write(b, "points.gltf"), "no triangles in the default scene");
    expect_error(write(b, "points.gltf"), "points.gltf: no triangles");
}

TEST_F(GltfLoaderTest, ErrorIndexOutOfRange) {
    Builder b;
    int pos = b.positions({kTriA});
    int idx = b.indices16({0, 1, 3});
    b.scene({b.node(b.mesh({Builder::prim(pos, idx)}))});
    expect_error(write(b, "badindex.gltf"), "out of range");
}

TEST_F(GltfLoaderTest, ErrorAccessorPastEndOfView) {
    Builder b;
    int pos = b.positions({kTriA});
    b.model.accessors[size_t(pos)].count = 6;  // the view holds 3
    b.scene({b.node(b.mesh({Builder::prim(pos)}))});
    expect_error(write(b, "pastend.gltf"), "accessor 0 reads past the end of buffer view 0");
}

TEST_F(GltfLoaderTest, ErrorAccessorOffsetPastEndOfView) {
    Builder b;
    int pos = b.positions({kTriA});
    b.model.accessors[size_t(pos)].byteOffset = 4;  // last vertex now overruns by 4 bytes
    b.scene({b.node(b.mesh({Builder::prim(pos)}))});
    expect_error(write(b, "offset.gltf"), "reads past the end");
}

TEST_F(GltfLoaderTest, ErrorNodeCycle) {
    Builder b;
    int mesh = b.mesh({Builder::prim(b.positions({kTriA}))});
    b.node(mesh, {1});
    b.node(-1, {0});
    b.scene({0});
    expect_error(write(b, "cycle.gltf"), "more than once");
}

TEST_F(GltfLoaderTest, ErrorSharedNode) {
    Builder b;
    int mesh = b.mesh({Builder::prim(b.positions({kTriA}))});
    int shared = b.node(mesh);
    b.scene({b.node(-1, {shared}), b.node(-1, {shared})});
    expect_error(write(b, "shared.gltf"), "more than once");
}

TEST_F(GltfLoaderTest, ErrorNodeIndexOutOfRange) {
    Builder b;
    int mesh = b.mesh({Builder::prim(b.positions({kTriA}))});
    b.node(mesh, {7});
    b.scene({0});
    expect_error(write(b, "badnode.gltf"), "node 7");
}

TEST_F(GltfLoaderTest, ErrorOtherBadReferences) {
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.nodes[0].mesh = 3;
        expect_error(write(b, "badmesh.gltf"), "mesh 3");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.meshes[0].primitives[0].material = 2;
        expect_error(write(b, "badmaterial.gltf"), "material 2");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.nodes[0].camera = 0;
        expect_error(write(b, "badcamera.gltf"), "camera 0");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.scenes[0].nodes = {4};
        expect_error(write(b, "badroot.gltf"), "node 4");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.defaultScene = 3;
        expect_error(write(b, "badscene.gltf"), "scene 3");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.scenes.clear();
        b.model.defaultScene = -1;
        expect_error(write(b, "noscene.gltf"), "no scenes");
    }
    {
        Builder b = one_mesh({kTriA, kTriB}, 0);
        b.model.accessors[0].count = 4;
        expect_error(write(b, "notthree.gltf"), "multiple of 3");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.accessors[0].componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
        expect_error(write(b, "shortpos.gltf"), "expected FLOAT");
    }
    {
        Builder b = one_mesh({kTriA}, 16);
        b.model.accessors[1].componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
        expect_error(write(b, "floatidx.gltf"), "UNSIGNED_SHORT");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.bufferViews[0].byteLength += 64;  // view past the end of the buffer
        expect_error(write(b, "bigview.gltf"), "past the end of buffer 0");
    }
    {
        Builder b = one_mesh({kTriA}, 0);
        b.model.accessors[0].count = size_t(1) << 62;  // overflowing size arithmetic
        expect_error(write(b, "hugecount.gltf"), "past the end");
    }
}

// A vertex that is NaN, or infinite or beyond 1e18 once transformed, drops the
// triangles that use it; the rest of the primitive loads, in order.
TEST_F(GltfLoaderTest, UnusableVerticesDropTheirTrianglesAndWarn) {
    const float nan = std::nanf("");
    {
        // Non-indexed: triangle 1 has a NaN vertex, triangle 3 one that the
        // node's scale takes past 1e18 (1e17 * 100), triangle 4 an infinity.
        Tri far = {{{1e17, 0, 0}, {1, 0, 0}, {0, 1, 0}}};
        Builder b = one_mesh({kTriA, kTriB, kTriC, far, kTriA}, 0);
        auto& data = b.model.buffers[0].data;
        std::memcpy(data.data() + (3 + 2) * 12 + 4, &nan, 4);  // triangle 1, vertex 2, y
        const float inf = std::numeric_limits<float>::infinity();
        std::memcpy(data.data() + (12 + 0) * 12 + 8, &inf, 4);  // triangle 4, vertex 0, z
        b.model.accessors[0].minValues.clear();
        b.model.accessors[0].maxValues.clear();
        b.model.nodes[0].scale = {100, 1, 1};
        canopy::Scene s = canopy::load_gltf(write(b, "nan.gltf"));
        ASSERT_EQ(s.soup.size(), 2u);
        EXPECT_EQ(s.dropped_triangles, 3u);
        Xf scale;
        scale.m[0][0] = 100;
        expect_tri(s.soup.triangles[0], scale, kTriA, "triangle 0");
        expect_tri(s.soup.triangles[1], scale, kTriC, "kept triangle 2");
        ASSERT_EQ(s.warnings.size(), 1u);
        const std::string& w = s.warnings[0];
        EXPECT_NE(w.find("nan.gltf"), std::string::npos) << w;
        EXPECT_NE(w.find("mesh 0 primitive 0"), std::string::npos) << w;
        EXPECT_NE(w.find("3 of 5 triangles dropped"), std::string::npos) << w;
        EXPECT_NE(w.find("vertex 5 of accessor 0"), std::string::npos) << w;
    }
    {
        // Indexed: the NaN vertex is shared by two of three triangles.
        Builder b;
        std::vector<std::array<float, 3>> v = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {nan, 0, 0}, {1, 1, 0}};
        int pos = b.positions(v);
        b.model.accessors[size_t(pos)].minValues.clear();
        b.model.accessors[size_t(pos)].maxValues.clear();
        int idx = b.indices16({0, 3, 1, 0, 1, 2, 3, 4, 2});
        b.scene({b.node(b.mesh({Builder::prim(pos, idx)}))});
        canopy::Scene s = canopy::load_gltf(write(b, "nan_indexed.glb", Format::Glb));
        ASSERT_EQ(s.soup.size(), 1u);
        EXPECT_EQ(s.dropped_triangles, 2u);
        expect_tri(s.soup.triangles[0], Xf{}, Tri{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}}, "kept triangle");
        ASSERT_EQ(s.warnings.size(), 1u);
        EXPECT_NE(s.warnings[0].find("2 of 3 triangles dropped"), std::string::npos) << s.warnings[0];
        EXPECT_NE(s.warnings[0].find("vertex 3 of accessor 0"), std::string::npos) << s.warnings[0];
    }
    {
        // Every triangle unusable: an error that says why.
        Tri big = {{{1e30, 0, 0}, {1, 0, 0}, {0, 1, 0}}};
        Builder b = one_mesh({big}, 0);
        b.model.nodes[0].scale = {1e20, 1, 1};
        expect_error(write(b, "inf.gltf"), "no usable triangles in the default scene (all 1 have a NaN");
    }
}

TEST_F(GltfLoaderTest, PointsLinesAndPositionlessPrimitivesSkippedWithAWarning) {
    Builder b;
    int pos = b.positions({kTriA, kTriB});
    tinygltf::Primitive no_position = Builder::prim(pos);
    no_position.attributes.clear();
    no_position.attributes["NORMAL"] = pos;
    b.scene({b.node(b.mesh({Builder::prim(pos, -1, -1, TINYGLTF_MODE_POINTS), Builder::prim(pos),
                            Builder::prim(pos, -1, -1, TINYGLTF_MODE_LINE), no_position,
                            Builder::prim(pos, -1, -1, TINYGLTF_MODE_LINE_STRIP)}))});
    canopy::Scene s = canopy::load_gltf(write(b, "mixed.gltf"));
    expect_identity_tris(s, {kTriA, kTriB});
    EXPECT_EQ(s.dropped_triangles, 0u);
    ASSERT_EQ(s.warnings.size(), 4u);
    EXPECT_NE(s.warnings[0].find("mixed.gltf: mesh 0 primitive 0 is POINTS, skipped"), std::string::npos) << s.warnings[0];
    EXPECT_NE(s.warnings[1].find("mesh 0 primitive 2 is LINES, skipped"), std::string::npos) << s.warnings[1];
    EXPECT_NE(s.warnings[2].find("mesh 0 primitive 3 has no POSITION attribute, skipped"), std::string::npos)
        << s.warnings[2];
    EXPECT_NE(s.warnings[3].find("mesh 0 primitive 4 is LINE_STRIP, skipped"), std::string::npos) << s.warnings[3];
}

// Textures are never sampled: a missing image file or a dangling texture
// reference is a warning, and the scene loads.
TEST_F(GltfLoaderTest, MissingTexturesWarn) {
    Builder b = one_mesh({kTriA}, 0);
    tinygltf::Image img;
    img.uri = "no_such_texture.png";
    b.model.images.push_back(img);
    tinygltf::Texture tex;
    tex.source = 0;
    b.model.textures.push_back(tex);
    tinygltf::Texture dangling;
    dangling.source = 4;
    b.model.textures.push_back(dangling);
    tinygltf::Material m;
    m.pbrMetallicRoughness.baseColorTexture.index = 0;
    m.normalTexture.index = 9;
    m.emissiveTexture.index = 1;
    b.model.materials.push_back(m);
    b.model.meshes[0].primitives[0].material = 0;
    const fs::path file = write(b, "textures.gltf");
    canopy::Scene s = canopy::load_gltf(file);
    expect_identity_tris(s, {kTriA});
    std::string all;
    for (const std::string& w : s.warnings) {
        EXPECT_EQ(w.rfind(file.string() + ": ", 0), 0u) << w;
        all += w + "\n";
    }
    EXPECT_NE(all.find("image[0]"), std::string::npos) << all;  // tinygltf's: the file is missing
    EXPECT_NE(all.find("material 0 normalTexture refers to texture 9, which does not exist (2 textures)"),
              std::string::npos) << all;
    EXPECT_NE(all.find("texture 1 refers to image 4, which does not exist (1 images)"), std::string::npos) << all;
    EXPECT_EQ(all.find("baseColorTexture"), std::string::npos) << all;  // texture 0 itself is well formed
}

TEST_F(GltfLoaderTest, ErrorDeepHierarchy) {
    Builder b;
    int mesh = b.mesh({Builder::prim(b.positions({kTriA}))});
    const int depth = 5000;
    for (int i = 0; i < depth; ++i) b.node(i + 1 < depth ? -1 : mesh, i + 1 < depth ? std::vector<int>{i + 1} : std::vector<int>{});
    b.scene({0});
    expect_error(write(b, "deep.gltf"), "deeper than");
}

// ---------------------------------------------------------------- lights

// The KHR_lights_punctual reference tinygltf 2.7 leaves in node.extensions
// (its Node has no light field).
void attach_light(Builder& b, int node, int light) {
    tinygltf::Value::Object ref;
    ref["light"] = tinygltf::Value(light);
    b.model.nodes[size_t(node)].extensions["KHR_lights_punctual"] = tinygltf::Value(ref);
}

void expect_light_at(const canopy::Light& got, const Xf& world, const std::string& what) {
    expect_vec(got.position, world.point({0, 0, 0}), what + " position");
    expect_vec(got.direction, normalized(world.dir({0, 0, -1})), what + " direction");
    EXPECT_NEAR(glm::length(got.direction), 1.0, kTol) << what;
}

TEST_F(GltfLoaderTest, LightsPlacedByNestedNodeTransforms) {
    //   scene roots: [mesh node, P, Q]
    //   P (translation, rotation, non-uniform scale), children [A, S]
    //     A: point light 0 (translation)
    //     S: spot light 1 (translation, rotation), children [D]
    //       D: directional light 2 (translation, rotation)
    //   Q: point light 0 again (rotated -90 degrees about x: its -z is -y)
    // Expected lights in node order: A, S, D, Q.
    Builder b;
    tinygltf::Light point;
    point.type = "point";
    point.name = "bulb";
    point.color = {1.0, 0.5, 0.25};
    point.intensity = 20;
    point.range = 3;
    tinygltf::Light spot;
    spot.type = "spot";
    spot.name = "torch";
    spot.intensity = 5;
    spot.spot.innerConeAngle = 0.3;
    spot.spot.outerConeAngle = 0.5;
    tinygltf::Light sun;
    sun.type = "directional";
    sun.name = "sun";
    sun.color = {0.9, 0.9, 1.0};
    sun.intensity = 2;
    b.model.lights = {point, spot, sun};

    const int mesh_node = b.node(b.mesh({Builder::prim(b.positions({kTriA}))}));
    const int d = b.node();
    attach_light(b, d, 2);
    const int s = b.node(-1, {d});
    attach_light(b, s, 1);
    const int a = b.node();
    attach_light(b, a, 0);
    const int p = b.node(-1, {a, s});
    const int q = b.node();
    attach_light(b, q, 0);
    b.scene({mesh_node, p, q});

    const std::vector<double> p_t = {1, 2, -3}, p_r = axis_angle(1, 2, 3, 0.9), p_s = {2, 0.5, 3};
    const std::vector<double> a_t = {0.5, -1, 2};
    const std::vector<double> s_t = {0, 1, 0}, s_r = axis_angle(1, 0, 0, -0.6);
    const std::vector<double> d_t = {-2, 0, 1}, d_r = axis_angle(0, 1, 0, 1.1);
    const std::vector<double> q_t = {4, 5, 6}, q_r = axis_angle(1, 0, 0, -1.5707963267948966);
    const std::vector<double> none = {0, 0, 0, 1}, unit = {1, 1, 1};
    auto& nodes = b.model.nodes;
    nodes[size_t(p)].translation = p_t;
    nodes[size_t(p)].rotation = p_r;
    nodes[size_t(p)].scale = p_s;
    nodes[size_t(a)].translation = a_t;
    nodes[size_t(s)].translation = s_t;
    nodes[size_t(s)].rotation = s_r;
    nodes[size_t(d)].translation = d_t;
    nodes[size_t(d)].rotation = d_r;
    nodes[size_t(q)].translation = q_t;
    nodes[size_t(q)].rotation = q_r;

    const Xf P = trs(p_t, p_r, p_s);
    const Xf A = compose(P, trs(a_t, none, unit));
    const Xf S = compose(P, trs(s_t, s_r, unit));
    const Xf D = compose(S, trs(d_t, d_r, unit));
    const Xf Q = trs(q_t, q_r, unit);

    for (Format f : {Format::EmbeddedGltf, Format::Glb}) {
        const std::string name = f == Format::Glb ? "lights.glb" : "lights.gltf";
        canopy::Scene sc = canopy::load_gltf(write(b, name, f));
        ASSERT_EQ(sc.lights.size(), 4u) << name;
        const canopy::Light &la = sc.lights[0], &ls = sc.lights[1], &ld = sc.lights[2], &lq = sc.lights[3];

        EXPECT_EQ(la.type, canopy::Light::Type::Point);
        EXPECT_EQ(la.name, "bulb");
        expect_vec(la.color, {1.0, 0.5, 0.25}, "point color");
        EXPECT_NEAR(la.intensity, 20.0, kTol);
        EXPECT_NEAR(la.range, 3.0, kTol);
        expect_light_at(la, A, name + " point (node A)");

        EXPECT_EQ(ls.type, canopy::Light::Type::Spot);
        EXPECT_EQ(ls.name, "torch");
        expect_vec(ls.color, {1, 1, 1}, "spot color");
        EXPECT_NEAR(ls.intensity, 5.0, kTol);
        EXPECT_EQ(ls.range, 0.0f);
        EXPECT_NEAR(ls.inner_cone, 0.3, kTol);
        EXPECT_NEAR(ls.outer_cone, 0.5, kTol);
        expect_light_at(ls, S, name + " spot (node S)");

        EXPECT_EQ(ld.type, canopy::Light::Type::Directional);
        EXPECT_EQ(ld.name, "sun");
        expect_vec(ld.color, {0.9, 0.9, 1.0}, "sun color");
        expect_light_at(ld, D, name + " directional (node D, under S)");

        EXPECT_EQ(lq.type, canopy::Light::Type::Point);
        EXPECT_EQ(lq.name, "bulb");
        expect_light_at(lq, Q, name + " point (node Q)");
        expect_vec(lq.position, {4, 5, 6}, "node Q position");
        expect_vec(lq.direction, {0, -1, 0}, "node Q: -z rotated -90 degrees about x is -y");
    }
}

// glTF text written by hand, for what tinygltf's writer cannot express: node 0
// holds kTriA (embedded buffer), `nodes` follow it and are all scene roots,
// `lights` is KHR_lights_punctual's "lights" array (none: no such extension)
// and `materials` the "materials" array (when given, the triangle uses material 0).
// Only the first `roots` of `nodes` are roots when `roots` is given.
std::string raw_gltf(const std::vector<std::string>& nodes, const std::optional<std::string>& lights,
                     const std::string& materials = "", std::optional<size_t> roots = std::nullopt) {
    std::string root_list = "0", node_list = "{\"mesh\":0}";
    for (size_t i = 0; i < nodes.size(); ++i) {
        if (i < roots.value_or(nodes.size())) root_list.append(",").append(std::to_string(i + 1));
        node_list.append(",").append(nodes[i]);
    }
    std::string t = "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[" + root_list + "]}],";
    t += "\"nodes\":[" + node_list + "],";
    t += "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0}";
    t += materials.empty() ? "}]}]," : ",\"material\":0}]}],";
    // kTriA's three vertices, little-endian floats.
    t += "\"buffers\":[{\"byteLength\":36,\"uri\":\"data:application/octet-stream;base64,"
         "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA\"}],";
    t += "\"bufferViews\":[{\"buffer\":0,\"byteLength\":36}],";
    t += "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":3,\"type\":\"VEC3\","
         "\"min\":[0,0,0],\"max\":[1,1,0]}]";
    if (!materials.empty()) t += ",\"materials\":" + materials;
    if (lights)
        t += ",\"extensionsUsed\":[\"KHR_lights_punctual\"],\"extensions\":{\"KHR_lights_punctual\":{\"lights\":" +
             *lights + "}}";
    return t + "}";
}

// A node carrying the light whose index is written `ref`, with members `more`.
std::string light_node(const std::string& ref, const std::string& more = "") {
    std::string node = "{\"extensions\":{\"KHR_lights_punctual\":{\"light\":" + ref + "}}";
    if (!more.empty()) node.append(",").append(more);
    return node + "}";
}

TEST_F(GltfLoaderTest, LightDefaults) {
    const std::string lights = R"([{"type":"point"},{"type":"spot","spot":{}},{"type":"directional"}])";
    canopy::Scene s = canopy::load_gltf(
        write_text("defaults.gltf", raw_gltf({light_node("0"), light_node("1"), light_node("2")}, lights)));
    ASSERT_EQ(s.lights.size(), 3u);
    const canopy::Light::Type types[] = {canopy::Light::Type::Point, canopy::Light::Type::Spot,
                                         canopy::Light::Type::Directional};
    for (size_t i = 0; i < 3; ++i) {
        const canopy::Light& l = s.lights[i];
        const std::string what = "light " + std::to_string(i);
        EXPECT_EQ(l.type, types[i]) << what;
        EXPECT_EQ(l.name, "") << what;
        expect_vec(l.color, {1, 1, 1}, what + " color");
        EXPECT_EQ(l.intensity, 1.0f) << what;
        EXPECT_EQ(l.range, 0.0f) << what;
        EXPECT_EQ(l.inner_cone, 0.0f) << what;
        EXPECT_NEAR(l.outer_cone, 0.78539816339744831, 1e-7) << what;
        expect_vec(l.position, {0, 0, 0}, what + " position");
        expect_vec(l.direction, {0, 0, -1}, what + " direction");
    }
    EXPECT_TRUE(canopy::load_gltf(write_text("nolights.gltf", raw_gltf({}, std::nullopt))).lights.empty());
    EXPECT_TRUE(canopy::load_gltf(write_text("unused.gltf", raw_gltf({}, lights))).lights.empty());
}

TEST_F(GltfLoaderTest, LightsInNodeOrder) {
    // Nodes 1..4 are roots in that order; node 2 has children [6, 5] and
    // node 5 a child 7. Walk order: 1, 2, 6, 5, 7, 3, 4.
    std::string lights = "[";
    for (int i = 0; i < 8; ++i) {
        if (i) lights += ",";
        lights += "{\"type\":\"point\",\"name\":\"L" + std::to_string(i) + "\"}";
    }
    lights += "]";
    std::vector<std::string> nodes = {
        light_node("1"),
        light_node("2", "\"children\":[6,5]"),
        light_node("3"),
        "{}",
        light_node("5", "\"children\":[7]"),
        light_node("6", "\"translation\":[0,0,1]"),
        light_node("7", "\"translation\":[0,2,0]"),
    };
    canopy::Scene s = canopy::load_gltf(write_text("order.gltf", raw_gltf(nodes, lights, "", 4)));
    const std::vector<std::string> want = {"L1", "L2", "L6", "L5", "L7", "L3"};
    ASSERT_EQ(s.lights.size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) EXPECT_EQ(s.lights[i].name, want[i]) << "light " << i;
    expect_vec(s.lights[2].position, {0, 0, 1}, "L6");
    expect_vec(s.lights[4].position, {0, 2, 0}, "L7");
}

TEST_F(GltfLoaderTest, SpotConeLimitsAccepted) {
    const std::string lights = R"([{"type":"spot","spot":{"innerConeAngle":0,"outerConeAngle":1.5707963267948966}},
                                   {"type":"spot","spot":{"innerConeAngle":1.5,"outerConeAngle":1.57}}])";
    canopy::Scene s = canopy::load_gltf(write_text("cones.gltf", raw_gltf({light_node("0"), light_node("1")}, lights)));
    ASSERT_EQ(s.lights.size(), 2u);
    EXPECT_NEAR(s.lights[0].outer_cone, 1.5707963267948966, 1e-7);
    EXPECT_NEAR(s.lights[1].inner_cone, 1.5, 1e-7);
}

TEST_F(GltfLoaderTest, PointLightUnderDegenerateTransformKeepsDefaultDirection) {
    canopy::Scene s = canopy::load_gltf(write_text(
        "flatpoint.gltf", raw_gltf({light_node("0", "\"scale\":[1,1,0],\"translation\":[1,2,3]")}, R"([{"type":"point"}])")));
    ASSERT_EQ(s.lights.size(), 1u);
    expect_vec(s.lights[0].position, {1, 2, 3}, "position");
    expect_vec(s.lights[0].direction, {0, 0, -1}, "direction");
}

struct BadFile {
    std::string name;
    std::string text;
    std::string needle;
};

TEST_F(GltfLoaderTest, ErrorLights) {
    const std::string point = R"([{"type":"point"}])";
    auto one = [](const std::string& light) { return "[" + light + "]"; };
    const std::vector<BadFile> cases = {
        // the node's reference
        {"index_range", raw_gltf({light_node("1")}, point), "node 1 refers to light 1, which does not exist (1 lights)"},
        {"index_negative", raw_gltf({light_node("-1")}, point), "node 1 refers to light -1, which does not exist"},
        {"index_huge", raw_gltf({light_node("4294967296")}, point), "node 1 refers to light 4294967296, which does not exist"},
        {"index_string", raw_gltf({light_node("\"0\"")}, point), "node 1 KHR_lights_punctual light index is not an integer"},
        {"index_real", raw_gltf({light_node("0.5")}, point), "node 1 KHR_lights_punctual light index is not an integer"},
        {"index_bool", raw_gltf({light_node("true")}, point), "light index is not an integer"},
        {"index_missing", raw_gltf({R"({"extensions":{"KHR_lights_punctual":{}}})"}, point),
         "node 1 has KHR_lights_punctual without a light index"},
        {"index_null", raw_gltf({light_node("null")}, point), "node 1 has KHR_lights_punctual without a light index"},
        {"ext_not_object", raw_gltf({R"({"extensions":{"KHR_lights_punctual":0}})"}, point),
         "node 1 has a KHR_lights_punctual extension that is not a JSON object"},
        {"no_top_level", raw_gltf({light_node("0")}, std::nullopt),
         "node 1 refers to light 0, but the file has no KHR_lights_punctual lights"},
        {"empty_top_level", raw_gltf({light_node("0")}, "[]"), "but the file has no KHR_lights_punctual lights"},
        {"lights_not_array", raw_gltf({}, R"({"a":{"type":"point"}})"), "KHR_lights_punctual lights is not an array"},
        // the light itself
        {"type_unknown", raw_gltf({light_node("0")}, one(R"({"type":"area"})")),
         "light 0 has an unknown type \"area\" (expected point, spot or directional)"},
        {"type_case", raw_gltf({light_node("0")}, one(R"({"type":"Point"})")), "light 0 has an unknown type \"Point\""},
        {"type_missing", raw_gltf({light_node("0")}, one(R"({"intensity":1})")), "'type' property is missing"},
        {"type_number", raw_gltf({light_node("0")}, one(R"({"type":3})")), "'type' property is not a string type"},
        {"name_number", raw_gltf({}, one(R"({"type":"point","name":5})")), "light 0 name is not a string"},
        {"color_two", raw_gltf({}, one(R"({"type":"point","color":[1,1]})")), "light 0 color is not an array of 3 numbers"},
        {"color_four", raw_gltf({}, one(R"({"type":"point","color":[1,1,1,1]})")), "light 0 color is not an array of 3 numbers"},
        {"color_string", raw_gltf({}, one(R"({"type":"point","color":"red"})")), "light 0 color is not an array of 3 numbers"},
        {"color_element", raw_gltf({}, one(R"({"type":"point","color":[1,"x",1]})")), "light 0 color is not an array of 3 numbers"},
        {"color_negative", raw_gltf({}, one(R"({"type":"point","color":[1,-0.5,1]})")),
         "light 0 has an invalid color component -0.5 (must be finite and >= 0)"},
        {"color_huge", raw_gltf({}, one(R"({"type":"point","color":[1,1e300,1]})")), "light 0 has an invalid color component 1e+300"},
        {"intensity_negative", raw_gltf({}, one(R"({"type":"point","intensity":-1})")),
         "light 0 has an invalid intensity -1 (must be finite and >= 0)"},
        {"intensity_string", raw_gltf({}, one(R"({"type":"point","intensity":"bright"})")), "light 0 intensity is not a number"},
        {"intensity_huge", raw_gltf({}, one(R"({"type":"directional","intensity":1e39})")), "light 0 has an invalid intensity 1e+39"},
        // tinygltf's JSON parser (nlohmann) refuses numbers beyond double itself.
        {"intensity_overflow", raw_gltf({}, one(R"({"type":"point","intensity":1e999})")), "number overflow parsing '1e999'"},
        {"range_zero", raw_gltf({}, one(R"({"type":"point","range":0})")), "light 0 has an invalid range 0 (must be finite and > 0)"},
        {"range_negative", raw_gltf({}, one(R"({"type":"spot","spot":{},"range":-2})")), "light 0 has an invalid range -2"},
        {"range_string", raw_gltf({}, one(R"({"type":"point","range":"far"})")), "light 0 range is not a number"},
        {"spot_missing", raw_gltf({}, one(R"({"type":"spot"})")), "Spot light description not found"},
        {"spot_not_object", raw_gltf({}, one(R"({"type":"spot","spot":1})")), "\"spot\" is not a JSON object"},
        {"spot_inverted", raw_gltf({}, one(R"({"type":"spot","spot":{"innerConeAngle":0.6,"outerConeAngle":0.5}})")),
         "light 0 has invalid spot cone angles (inner 0.6, outer 0.5; need 0 <= inner < outer <= pi/2)"},
        {"spot_equal", raw_gltf({}, one(R"({"type":"spot","spot":{"innerConeAngle":0.5,"outerConeAngle":0.5}})")),
         "light 0 has invalid spot cone angles (inner 0.5, outer 0.5"},
        {"spot_inner_negative", raw_gltf({}, one(R"({"type":"spot","spot":{"innerConeAngle":-0.1}})")),
         "light 0 has invalid spot cone angles (inner -0.1, outer 0.785398163"},
        {"spot_outer_wide", raw_gltf({}, one(R"({"type":"spot","spot":{"outerConeAngle":1.6}})")),
         "light 0 has invalid spot cone angles (inner 0, outer 1.6"},
        {"spot_inner_string", raw_gltf({}, one(R"({"type":"spot","spot":{"innerConeAngle":"wide"}})")),
         "light 0 spot innerConeAngle is not a number"},
        {"spot_outer_string", raw_gltf({}, one(R"({"type":"spot","spot":{"outerConeAngle":[1]}})")),
         "light 0 spot outerConeAngle is not a number"},
        {"second_light", raw_gltf({}, R"([{"type":"point"},{"type":"point","intensity":-3}])"), "light 1 has an invalid intensity -3"},
        // placement
        {"spot_flat", raw_gltf({light_node("0", R"("scale":[1,1,0])")}, one(R"({"type":"spot","spot":{}})")),
         "light 0 (node 1) has no direction (its node transform maps -z to a zero or non-finite vector)"},
        {"directional_flat", raw_gltf({light_node("0", R"("matrix":[1,0,0,0, 0,1,0,0, 0,0,0,0, 0,0,0,1])")},
                                      one(R"({"type":"directional"})")),
         "light 0 (node 1) has no direction"},
        {"position_inf", raw_gltf({R"({"scale":[1e30,1e30,1e30],"children":[2]})", light_node("0", R"("translation":[1e30,0,0])")}, point, "", 1),
         "light 0 (node 2) has a non-finite position"},
    };
    for (const BadFile& c : cases) {
        SCOPED_TRACE(c.name);
        expect_error(write_text(c.name + ".gltf", c.text), c.needle);
    }
}

// ---------------------------------------------------------------- specular, ior, defaults

TEST_F(GltfLoaderTest, MaterialSpecularIorAndDefaults) {
    const std::string materials = R"([
        {"name":"tuned","pbrMetallicRoughness":{"metallicFactor":0},
         "extensions":{"KHR_materials_specular":{"specularFactor":0.5,"specularColorFactor":[0.2,0.4,2.0]},
                       "KHR_materials_ior":{"ior":1.33}}},
        {"name":"no pbr"},
        {"name":"ior zero","extensions":{"KHR_materials_ior":{"ior":0},"KHR_materials_specular":{}}},
        {"name":"ior one","extensions":{"KHR_materials_ior":{"ior":1},"KHR_materials_specular":{"specularFactor":0}}}
    ])";
    canopy::Scene s = canopy::load_gltf(write_text("specular.gltf", raw_gltf({}, std::nullopt, materials)));
    ASSERT_EQ(s.materials.size(), 5u);
    const canopy::Material &tuned = s.materials[0], &nopbr = s.materials[1], &zero = s.materials[2],
                           &one = s.materials[3], &def = s.materials[4];
    EXPECT_NEAR(tuned.specular, 0.5, kTol);
    expect_vec(tuned.specular_color, {0.2, 0.4, 2.0}, "tuned specularColorFactor (above 1 is allowed)");
    EXPECT_NEAR(tuned.ior, 1.33, kTol);
    EXPECT_EQ(tuned.metallic, 0.0f);
    // glTF: no pbrMetallicRoughness means baseColor 1, metallic 1, roughness 1.
    EXPECT_EQ(nopbr.base_color, glm::vec4(1.0f));
    EXPECT_EQ(nopbr.metallic, 1.0f);
    EXPECT_EQ(nopbr.roughness, 1.0f);
    EXPECT_EQ(nopbr.specular, 1.0f);
    expect_vec(nopbr.specular_color, {1, 1, 1}, "default specularColorFactor");
    EXPECT_EQ(nopbr.ior, 1.5f);
    EXPECT_EQ(zero.ior, 0.0f);  // kept as written: Fresnel 1 everywhere
    EXPECT_EQ(zero.specular, 1.0f);
    EXPECT_EQ(one.ior, 1.0f);
    EXPECT_EQ(one.specular, 0.0f);
    // The appended default material keeps its own values.
    EXPECT_EQ(def.name, "default");
    EXPECT_NEAR(def.base_color.r, 0.8, kTol);
    EXPECT_EQ(def.metallic, 0.0f);
    EXPECT_EQ(def.roughness, 1.0f);
    EXPECT_EQ(def.specular, 1.0f);
    EXPECT_EQ(def.ior, 1.5f);
}

TEST_F(GltfLoaderTest, ErrorMaterialSpecularIor) {
    auto mat = [](const std::string& extensions) {
        return raw_gltf({}, std::nullopt, R"([{"name":"ok"},{"extensions":{)" + extensions + "}}]");
    };
    const std::vector<BadFile> cases = {
        {"spec_negative", mat(R"("KHR_materials_specular":{"specularFactor":-0.1})"),
         "material 1 has an invalid specularFactor (must be a number in [0, 1])"},
        {"spec_above_one", mat(R"("KHR_materials_specular":{"specularFactor":1.5})"), "material 1 has an invalid specularFactor"},
        {"spec_string", mat(R"("KHR_materials_specular":{"specularFactor":"shiny"})"), "material 1 has an invalid specularFactor"},
        {"spec_color_two", mat(R"("KHR_materials_specular":{"specularColorFactor":[1,1]})"),
         "material 1 specularColorFactor is not an array of 3 numbers"},
        {"spec_color_string", mat(R"("KHR_materials_specular":{"specularColorFactor":"white"})"),
         "material 1 specularColorFactor is not an array of 3 numbers"},
        {"spec_color_negative", mat(R"("KHR_materials_specular":{"specularColorFactor":[1,-1,1]})"),
         "material 1 has an invalid specularColorFactor component -1 (must be finite and >= 0)"},
        {"spec_color_huge", mat(R"("KHR_materials_specular":{"specularColorFactor":[1,1,1e40]})"),
         "material 1 has an invalid specularColorFactor component 1e+40"},
        {"spec_not_object", mat(R"("KHR_materials_specular":0.5)"),
         "material 1 has a KHR_materials_specular extension that is not a JSON object"},
        {"ior_half", mat(R"("KHR_materials_ior":{"ior":0.5})"), "material 1 has an invalid ior 0.5 (must be 0 or >= 1)"},
        {"ior_negative", mat(R"("KHR_materials_ior":{"ior":-1.5})"), "material 1 has an invalid ior -1.5"},
        {"ior_huge", mat(R"("KHR_materials_ior":{"ior":1e300})"), "material 1 has an invalid ior 1e+300"},
        {"ior_string", mat(R"("KHR_materials_ior":{"ior":"glass"})"), "material 1 ior is not a number"},
        {"ior_not_object", mat(R"("KHR_materials_ior":1.5)"), "material 1 has a KHR_materials_ior extension that is not a JSON object"},
        {"emissive_not_object", mat(R"("KHR_materials_emissive_strength":[2])"),
         "material 1 has a KHR_materials_emissive_strength extension that is not a JSON object"},
        // Finite doubles that overflow a float (found by fuzz_scene's checks).
        {"emissive_strength_huge", mat(R"("KHR_materials_emissive_strength":{"emissiveStrength":1e39})"),
         "material 1 has an invalid emissiveStrength"},
        {"base_color_huge", raw_gltf({}, std::nullopt, R"([{"pbrMetallicRoughness":{"baseColorFactor":[1e39,1,1,1]}}])"),
         "material 0 has an invalid baseColorFactor component 1e+39 (not a finite float)"},
        {"metallic_huge", raw_gltf({}, std::nullopt, R"([{"pbrMetallicRoughness":{"metallicFactor":1e300}}])"),
         "material 0 has an invalid metallicFactor 1e+300"},
        {"emissive_huge", raw_gltf({}, std::nullopt, R"([{"emissiveFactor":[0,-1e40,0]}])"),
         "material 0 has an invalid emissiveFactor component -1e+40"},
    };
    for (const BadFile& c : cases) {
        SCOPED_TRACE(c.name);
        expect_error(write_text(c.name + ".gltf", c.text), c.needle);
    }
}

// Factors outside glTF's [0, 1] are clamped, each with a warning.
TEST_F(GltfLoaderTest, MaterialFactorsOutsideTheirRangeAreClampedWithAWarning) {
    const std::string text = raw_gltf(
        {}, std::nullopt,
        R"([{"pbrMetallicRoughness":{"baseColorFactor":[1.5,0.5,-0.25,1],"metallicFactor":2,"roughnessFactor":-1},)"
        R"("emissiveFactor":[0,3,0]}])");
    const fs::path file = write_text("clamped.gltf", text);
    const canopy::Scene s = canopy::load_gltf(file);
    ASSERT_GE(s.materials.size(), 1u);
    const canopy::Material& m = s.materials[0];
    EXPECT_EQ(m.base_color, glm::vec4(1.0f, 0.5f, 0.0f, 1.0f));
    EXPECT_EQ(m.metallic, 1.0f);
    EXPECT_EQ(m.roughness, 0.0f);
    EXPECT_EQ(m.emissive, glm::vec3(0.0f, 1.0f, 0.0f));
    ASSERT_EQ(s.warnings.size(), 5u);
    EXPECT_NE(s.warnings[0].find("material 0 baseColorFactor component 1.5 is outside [0, 1]; clamped"), std::string::npos)
        << s.warnings[0];
    EXPECT_NE(s.warnings[3].find("material 0 roughnessFactor -1 is outside [0, 1]; clamped"), std::string::npos)
        << s.warnings[3];
}

// ---------------------------------------------------------------- the project's own scenes

fs::path project_scenes_dir() {
#ifdef CANOPY_SOURCE_DIR
    return fs::path(CANOPY_SOURCE_DIR) / "scenes";
#else
    return fs::path("/work/main") / "scenes";
#endif
}

// What tools/make_scenes.py writes into scenes/.
struct ProjectScene {
    std::string file;
    size_t triangles;
    std::vector<canopy::Light::Type> lights;  // in node order
    size_t mirror_triangles;                  // metallic 1, roughness 0; every other one rough (0.8), metallic 0
    float mirror_grey;                        // the mirrors' base colour
};

TEST(GltfProjectScenes, LightsAndMaterials) {
    using T = canopy::Light::Type;
    const std::vector<ProjectScene> table = {
        {"no_lights.gltf", 14, {}, 0, 0.0f},
        {"lights_behind.gltf", 2, {T::Point, T::Spot, T::Directional}, 0, 0.0f},
        {"spot_and_point.gltf", 38, {T::Spot, T::Point, T::Directional}, 0, 0.0f},
        {"one_mirror.gltf", 16, {T::Point}, 2, 0.9f},
        {"facing_mirrors.gltf", 18, {T::Point}, 4, 0.95f},
        {"shadow_gap.gltf", 4, {T::Point}, 0, 0.0f},
    };
    const fs::path dir = project_scenes_dir();
    for (const ProjectScene& want : table) {
        SCOPED_TRACE(want.file);
        canopy::Scene s;
        ASSERT_NO_THROW(s = canopy::load_gltf(dir / want.file));
        EXPECT_EQ(s.soup.size(), want.triangles);
        EXPECT_TRUE(s.camera.has_value());
        ASSERT_EQ(s.lights.size(), want.lights.size());
        for (size_t i = 0; i < want.lights.size(); ++i) EXPECT_EQ(s.lights[i].type, want.lights[i]) << "light " << i;
        size_t mirrors = 0;
        for (size_t t = 0; t < s.soup.size(); ++t) {
            const canopy::Material& m = s.materials[s.soup.material[t]];
            if (m.metallic == 1.0f && m.roughness == 0.0f) {
                ++mirrors;
                EXPECT_EQ(m.base_color, glm::vec4(glm::vec3(want.mirror_grey), 1.0f)) << m.name;
            } else {
                EXPECT_EQ(m.metallic, 0.0f) << "triangle " << t << " (" << m.name << ")";
                EXPECT_NEAR(m.roughness, 0.8f, 1e-6) << "triangle " << t << " (" << m.name << ")";
            }
        }
        EXPECT_EQ(mirrors, want.mirror_triangles);
    }

    // Every light of lights_behind.gltf is on the far side of the floor (y = 0, facing +y) from the camera.
    canopy::Scene behind = canopy::load_gltf(dir / "lights_behind.gltf");
    ASSERT_EQ(behind.lights.size(), 3u);
    for (const canopy::Triangle& t : behind.soup.triangles)
        for (const glm::vec3& v : t.v) EXPECT_EQ(v.y, 0.0f);
    ASSERT_TRUE(behind.camera.has_value());
    EXPECT_GT(behind.camera->eye.y, 0.0f);
    EXPECT_LT(behind.camera->forward.y, 0.0f);
    expect_vec(behind.lights[0].position, {0, -1, 0}, "point below the floor");
    expect_vec(behind.lights[1].position, {0, -2, 0}, "spot below the floor");
    expect_vec(behind.lights[1].direction, {0, -1, 0}, "spot shining down, away from the floor");
    expect_vec(behind.lights[2].direction, {0, 1, 0}, "directional light travelling up, into the floor's underside");

    canopy::Scene sp = canopy::load_gltf(dir / "spot_and_point.gltf");
    ASSERT_EQ(sp.lights.size(), 3u);
    expect_vec(sp.lights[0].direction, {0, -1, 0}, "spot straight down");
    EXPECT_NEAR(sp.lights[0].inner_cone, 0.3, kTol);
    EXPECT_NEAR(sp.lights[0].outer_cone, 0.5, kTol);
    EXPECT_NEAR(sp.lights[1].range, 3.0, kTol);
    EXPECT_LT(sp.lights[2].direction.y, -0.5f);
    EXPECT_GT(std::fabs(sp.lights[2].direction.x) + std::fabs(sp.lights[2].direction.z), 0.5f) << "not slanted";
    EXPECT_NE(sp.lights[0].color, sp.lights[1].color);
    EXPECT_NE(sp.lights[1].color, sp.lights[2].color);
    EXPECT_NE(sp.lights[0].color, sp.lights[2].color);

    canopy::Scene gap = canopy::load_gltf(dir / "shadow_gap.gltf");
    ASSERT_EQ(gap.lights.size(), 1u);
    expect_vec(gap.lights[0].position, {0, 5, 0}, "lamp above the occluder");
    size_t occluder = 0;
    for (const canopy::Triangle& t : gap.soup.triangles)
        if (t.v[0].y > 0.0f) {
            ++occluder;
            for (const glm::vec3& v : t.v) {
                EXPECT_EQ(v.y, 0.001f);
                EXPECT_LE(std::fabs(v.x), 0.5f);
                EXPECT_LE(std::fabs(v.z), 0.5f);
            }
        }
    EXPECT_EQ(occluder, 2u);

    // The table covers every scene the script writes (step_pyramid.gltf has no lights and a copper slab).
    for (const auto& entry : fs::directory_iterator(dir)) {
        const std::string name = entry.path().filename().string();
        if (entry.path().extension() != ".gltf" || name == "step_pyramid.gltf") continue;
        EXPECT_TRUE(std::any_of(table.begin(), table.end(), [&](const ProjectScene& p) { return p.file == name; }))
            << name << " is not in the table";
    }
    canopy::Scene pyramid = canopy::load_gltf(dir / "step_pyramid.gltf");
    EXPECT_EQ(pyramid.soup.size(), 36u);
    EXPECT_TRUE(pyramid.lights.empty());
}

// ---------------------------------------------------------------- shared models

fs::path shared_scenes_dir() {
    if (const char* env = std::getenv("CANOPY_SHARED_SCENES"); env && *env) return fs::path(env);
#ifdef CANOPY_SOURCE_DIR
    return fs::path(CANOPY_SOURCE_DIR) / ".." / "shared" / "scenes";
#else
    return fs::path("/work/main") / ".." / "shared" / "scenes";
#endif
}

TEST(GltfSharedScenes, TriangleCountsMatchTrimesh) {
    const fs::path dir = shared_scenes_dir();
    if (!fs::is_directory(dir)) GTEST_SKIP() << "shared scenes directory " << dir << " not found (set CANOPY_SHARED_SCENES)";
    const std::vector<std::pair<std::string, size_t>> table = {
        {"cornell_box", 36},          {"avocado", 682},          {"suzanne", 3936},
        {"duck", 4212},               {"antique_camera", 20066}, {"nasa_voyager", 20390},
        {"nasa_dsn34_antenna", 31842}, {"dabrovic_sponza", 66454}, {"stanford_bunny", 69451},
        {"flight_helmet", 94722},     {"toy_car", 108936},       {"stanford_dragon_res2", 202520},
    };
    size_t checked = 0;
    for (const auto& [name, count] : table) {
        const fs::path p = dir / (name + ".glb");
        if (!fs::exists(p)) {
            ADD_FAILURE() << p << " is missing";
            continue;
        }
        try {
            canopy::Scene s = canopy::load_gltf(p);
            EXPECT_EQ(s.soup.size(), count) << name;
            EXPECT_EQ(s.soup.material.size(), s.soup.size()) << name;
            ASSERT_FALSE(s.materials.empty()) << name;
            for (uint32_t m : s.soup.material) ASSERT_LT(m, s.materials.size()) << name;
            canopy::Aabb box = s.soup.bounds();
            EXPECT_FALSE(box.empty()) << name;
            ++checked;
        } catch (const std::exception& e) {
            ADD_FAILURE() << name << ": " << e.what();
        }
    }
    // Any other .glb in the directory must at least load.
    for (const auto& entry : fs::directory_iterator(dir)) {
        if (entry.path().extension() != ".glb") continue;
        EXPECT_NO_THROW(canopy::load_gltf(entry.path())) << entry.path();
    }
    EXPECT_EQ(checked, table.size());
}

TEST(GltfSharedScenes, DuckCameraAndBounds) {
    const fs::path p = shared_scenes_dir() / "duck.glb";
    if (!fs::exists(p)) GTEST_SKIP() << p << " not found (set CANOPY_SHARED_SCENES)";
    canopy::Scene s = canopy::load_gltf(p);
    EXPECT_TRUE(s.camera.has_value());
    if (s.camera) {
        EXPECT_NEAR(glm::length(s.camera->forward), 1.0, 1e-5);
        EXPECT_NEAR(glm::length(s.camera->up), 1.0, 1e-5);
        EXPECT_GT(s.camera->yfov, 0.0f);
    }
    canopy::Aabb box = s.soup.bounds();
    EXPECT_NEAR(box.lo.x, -0.693, 1e-2);
    EXPECT_NEAR(box.lo.y, 0.099, 1e-2);
    EXPECT_NEAR(box.lo.z, -0.613, 1e-2);
    EXPECT_NEAR(box.hi.x, 0.962, 1e-2);
    EXPECT_NEAR(box.hi.y, 1.640, 1e-2);
    EXPECT_NEAR(box.hi.z, 0.539, 1e-2);
}

}  // namespace
