// The harness of the end-to-end tests (test_cli, test_bad_input): runs the
// built `canopy` (CANOPY_BINARY) as a child process in a fresh directory and
// collects its exit code, stdout and stderr.
#pragma once

#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "test_support.h"

extern char** environ;

namespace cli_test {

namespace fs = std::filesystem;

struct Result {
    int code = -1;          // exit status, or -1 when killed by a signal / timed out
    int signal = 0;         // the signal that ended it, if any
    bool timed_out = false;
    std::string out, err;
};

inline std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

inline std::ostream& operator<<(std::ostream& os, const Result& r) {
    os << "exit code " << r.code;
    if (r.signal) os << " (signal " << r.signal << ")";
    if (r.timed_out) os << " (timed out)";
    return os << "\n--- stdout ---\n" << r.out << "--- stderr ---\n" << r.err << "--------------";
}

inline int count_lines(const std::string& s) { return int(std::count(s.begin(), s.end(), '\n')); }

class Cli : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = canopy::test::fresh_test_dir("canopy_test_cli");
    }
    void TearDown() override {
        std::error_code ec;
        if (!HasFailure()) fs::remove_all(dir_, ec);  // kept on failure, for a look
    }
    std::string path(const std::string& name) const { return (dir_ / name).string(); }

    void write_file(const std::string& name, const std::string& bytes) const {
        std::ofstream out(path(name), std::ios::binary);
        out.write(bytes.data(), std::streamsize(bytes.size()));
        ASSERT_TRUE(out.good()) << path(name);
    }

    // Runs CANOPY_BINARY with `args` in the test's directory; stdout and stderr
    // go to files there. Killed after `timeout_s`. `env` entries ("NAME=value")
    // are added to (or replace those of) this process's environment.
    Result run(const std::vector<std::string>& args, int timeout_s = 60, const std::vector<std::string>& env = {}) {
        std::vector<std::string> argv_s = {CANOPY_BINARY};
        argv_s.insert(argv_s.end(), args.begin(), args.end());
        return run_program(argv_s, timeout_s, env);
    }

    // Starts a program (argv[0] a path) in the test's directory without waiting:
    // stdout and stderr to `out_path` and `err_path`, `env` entries ("NAME=value")
    // added to (or replacing those of) this process's environment. Returns its
    // pid, or -1 (the failure reported).
    pid_t spawn_program(std::vector<std::string> argv_s, const std::string& out_path, const std::string& err_path,
                        const std::vector<std::string>& env = {}) {
        std::vector<char*> argv;
        for (std::string& a : argv_s) argv.push_back(a.data());
        argv.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
        posix_spawn_file_actions_addopen(&fa, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        // Run in the test directory, so default outputs (canopy.png) land there.
        const fs::path old_cwd = fs::current_path();
        fs::current_path(dir_);
        pid_t pid = -1;
        std::vector<std::string> env_s;
        for (char** e = environ; *e; ++e) {
            const std::string entry = *e;
            const std::string name = entry.substr(0, entry.find('='));
            bool replaced = false;
            for (const std::string& x : env) replaced |= x.substr(0, x.find('=')) == name;
            if (!replaced) env_s.push_back(entry);
        }
        env_s.insert(env_s.end(), env.begin(), env.end());
        std::vector<char*> envp;
        for (std::string& e : env_s) envp.push_back(e.data());
        envp.push_back(nullptr);
        const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), envp.data());
        fs::current_path(old_cwd);
        posix_spawn_file_actions_destroy(&fa);
        if (rc != 0) {
            ADD_FAILURE() << "posix_spawn " << argv_s[0] << ": " << std::strerror(rc);
            return -1;
        }
        return pid;
    }

    // The same, waiting for it (killed after `timeout_s`).
    Result run_program(std::vector<std::string> argv_s, int timeout_s = 60, const std::vector<std::string>& env = {}) {
        static int n = 0;
        const std::string tag = std::to_string(n++);
        const std::string out_path = path("stdout_" + tag), err_path = path("stderr_" + tag);
        Result r;
        const pid_t pid = spawn_program(std::move(argv_s), out_path, err_path, env);
        if (pid < 0) return r;
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
        int status = 0;
        for (;;) {
            pid_t w = ::waitpid(pid, &status, WNOHANG);
            if (w == pid) break;
            if (w < 0 && errno != EINTR) {
                ADD_FAILURE() << "waitpid: " << std::strerror(errno);
                return r;
            }
            if (std::chrono::steady_clock::now() > deadline) {
                ::kill(pid, SIGKILL);
                ::waitpid(pid, &status, 0);
                r.timed_out = true;
                break;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
        if (WIFEXITED(status)) r.code = WEXITSTATUS(status);
        if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
        r.out = slurp(out_path);
        r.err = slurp(err_path);
        return r;
    }

    // A bad-input run: exit code 2, not a crash, one line on stderr naming
    // `file` and containing one of `words`; nothing on stdout.
    void expect_input_error(const Result& r, const std::string& file, const std::vector<std::string>& words) {
        EXPECT_EQ(r.code, 2) << r;
        EXPECT_EQ(r.signal, 0) << r;
        EXPECT_EQ(count_lines(r.err), 1) << "stderr is not exactly one line\n" << r;
        EXPECT_TRUE(!r.err.empty() && r.err.back() == '\n') << r;
        EXPECT_NE(r.err.find(file), std::string::npos) << "stderr does not name " << file << "\n" << r;
        bool word = false;
        for (const std::string& w : words) word |= r.err.find(w) != std::string::npos;
        EXPECT_TRUE(word) << "stderr says nothing about the problem (expected one of the words given)\n" << r;
        EXPECT_EQ(r.out, "") << r;
    }

    fs::path dir_;
};

}  // namespace cli_test
