// canopy verify's hard cases as tests: in the robust mode every case passes
// for every structure on the CPU reference and on the GPU (lavapipe in CI),
// and the fast mode fails some of them, each of which the robust mode fixes,
// so the suite is shown able to fail. The command itself: its exit codes.
#include <set>

#include "cli_support.h"
#include "test_support.h"
#include "verify/tracers.h"
#include "verify/verify.h"

namespace canopy {
namespace {

using verify::SuiteRow;

// Fewer rays than the command's default: the suite runs six times here.
verify::Options test_options() {
    verify::Options o;
    o.rays = 20000;
    return o;
}

std::string failures_of(const std::vector<SuiteRow>& rows) {
    std::string s;
    for (const SuiteRow& r : rows)
        if (!r.report.passed) s += "\n  " + r.tracer + " " + r.hard_case->id + ": " + r.report.measured;
    return s;
}

std::set<std::string> failed_cases(const std::vector<SuiteRow>& rows) {
    std::set<std::string> ids;
    for (const SuiteRow& r : rows)
        if (!r.report.passed) ids.insert(r.hard_case->id);
    return ids;
}

TEST(Verify, EveryCaseHasAnIdTitleAndCriterion) {
    std::set<std::string> ids;
    for (const verify::HardCase& c : verify::hard_cases()) {
        EXPECT_FALSE(c.id.empty());
        EXPECT_FALSE(c.title.empty()) << c.id;
        EXPECT_FALSE(c.criterion.empty()) << c.id;
        EXPECT_TRUE(bool(c.run)) << c.id;
        EXPECT_TRUE(ids.insert(c.id).second) << "duplicate id " << c.id;
    }
    EXPECT_GE(ids.size(), 14u);
}

class VerifySuite : public test::VulkanTest<::testing::TestWithParam<const StructureType*>> {};

TEST_P(VerifySuite, RobustModePassesEveryCaseOnTheCpuReference) {
    auto f = verify::cpu_tracers(*GetParam(), Accuracy::robust());
    const std::vector<SuiteRow> rows = verify::run_suite({f.get()}, {}, {}, test_options());
    ASSERT_EQ(rows.size(), verify::hard_cases().size());
    for (const SuiteRow& r : rows) EXPECT_GT(r.report.checked, 0u) << r.hard_case->id << " judged nothing";
    EXPECT_TRUE(failed_cases(rows).empty()) << failures_of(rows);
}

TEST_P(VerifySuite, RobustModePassesEveryCaseOnTheGpu) {
    auto f = verify::gpu_tracers(*ctx_, *GetParam(), Accuracy::robust());
    const std::vector<SuiteRow> rows = verify::run_suite({f.get()}, {}, {}, test_options());
    ASSERT_EQ(rows.size(), verify::hard_cases().size());
    EXPECT_TRUE(failed_cases(rows).empty()) << failures_of(rows);
}

// The fast mode breaks some cases on the GPU kernels; the robust mode passes
// each of them (the same cases, rays and structure), so every failure is one
// the robust knobs fix and the suite is not a test that cannot fail.
TEST_P(VerifySuite, EachCaseTheFastModeFailsTheRobustModeFixes) {
    // A quarter of the rays, and every case but invalid-rays: the fast mode's
    // NaN rays open every box on lavapipe (at 20,000 rays that case alone took
    // 40 s). The robust mode passes it in RobustModePassesEveryCaseOnTheGpu.
    verify::Options quarter = test_options();
    quarter.rays /= 4;
    std::vector<std::string> ids;
    for (const verify::HardCase& c : verify::hard_cases())
        if (c.id != "invalid-rays") ids.push_back(c.id);
    auto fast = verify::gpu_tracers(*ctx_, *GetParam(), Accuracy::fast());
    const std::vector<SuiteRow> fast_rows = verify::run_suite({fast.get()}, {}, ids, quarter);
    const std::set<std::string> failed = failed_cases(fast_rows);
    EXPECT_FALSE(failed.empty()) << "the fast mode passed every case: the suite cannot tell the modes apart";
    auto robust = verify::gpu_tracers(*ctx_, *GetParam(), Accuracy::robust());
    const std::vector<SuiteRow> fixed =
        verify::run_suite({robust.get()}, {}, std::vector<std::string>(failed.begin(), failed.end()), quarter);
    EXPECT_TRUE(failed_cases(fixed).empty()) << failures_of(fixed);
    std::string list;
    for (const std::string& id : failed) list += " " + id;
    RecordProperty("fast_mode_fails", list);
    std::printf("fast mode fails:%s\n", list.c_str());
}

INSTANTIATE_TEST_SUITE_P(Structures, VerifySuite, ::testing::ValuesIn(structures()), test::structure_name);

TEST(Verify, EmbreeRobustPassesTheWatertightCases) {
    auto f = verify::embree_tracers(Accuracy::robust(), true);
    const std::vector<SuiteRow> rows =
        verify::run_suite({f.get()}, {}, {"shared-edge", "far-sphere", "axis-plane", "lattice"}, test_options());
    EXPECT_TRUE(failed_cases(rows).empty()) << failures_of(rows);
}

TEST(Verify, UnknownCaseIsRefusedNamingTheKnownOnes) {
    auto f = verify::cpu_tracers(default_structure(), Accuracy::robust());
    try {
        verify::run_suite({f.get()}, {}, {"no-such-case"}, test_options());
        FAIL() << "no exception";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("no-such-case"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("shared-edge"), std::string::npos) << e.what();
    }
}

}  // namespace
}  // namespace canopy

namespace {
using namespace cli_test;
namespace verify = canopy::verify;

TEST_F(Cli, VerifyPassesInRobustModeAndExits6WhenACaseFails) {
    const Result ok = run({"verify", "--case", "shared-edge,slab-origins", "--accel", "sah,grid", "--backend", "both",
                           "--validate"}, 120);
    ASSERT_EQ(ok.code, 0) << ok;
    EXPECT_NE(ok.out.find("criterion:"), std::string::npos) << ok;
    EXPECT_NE(ok.out.find("sah (gpu)"), std::string::npos) << ok;
    EXPECT_NE(ok.out.find("grid (cpu)"), std::string::npos) << ok;
    EXPECT_NE(ok.out.find("8 of 8 case runs passed"), std::string::npos) << ok;
    const Result bad = run({"verify", "--case", "shared-edge", "--accel", "sah", "--backend", "cpu", "--accuracy", "fast",
                            "--json", "v.json"}, 120);
    EXPECT_EQ(bad.code, 6) << bad;
    EXPECT_NE(bad.out.find("FAIL"), std::string::npos) << bad;
    const std::string json = slurp(path("v.json"));
    EXPECT_NE(json.find("\"passed\": false"), std::string::npos) << json;
    EXPECT_NE(json.find("\"case\": \"shared-edge\""), std::string::npos) << json;
}

TEST_F(Cli, VerifyUnknownCaseIsAUsageError) {
    const Result r = run({"verify", "--case", "nope", "--backend", "cpu"});
    EXPECT_EQ(r.code, 2) << r;
    EXPECT_NE(r.err.find("nope"), std::string::npos) << r;
}

TEST_F(Cli, VerifyListsItsCases) {
    const Result r = run({"verify", "--list"});
    ASSERT_EQ(r.code, 0) << r;
    for (const verify::HardCase& c : verify::hard_cases()) EXPECT_NE(r.out.find(c.id), std::string::npos) << c.id << r;
}

}  // namespace
