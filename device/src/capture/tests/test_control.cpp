#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>

#include "capture/control_socket.hpp"
#include "capture/http_api.hpp"
#include "io/error.hpp"
#include "test_util.hpp"

// After the project's headers: httplib's macros must not reach Eigen's templates.
#include <httplib.h>

namespace hisc::capture {
namespace {

using Json = nlohmann::json;

struct FakeState {
  std::atomic<bool> recording{false};
  std::string refuse;  // start refuses with this when not empty
  ControlHandlers handlers() {
    return {[this]() -> std::string {
              if (!refuse.empty()) return refuse;
              recording = true;
              return "";
            },
            [this] { recording = false; }, [this] { return Json{{"recording", recording.load()}}; }};
  }
};

TEST(Token, OnlyTheExactTokenMatches) {
  EXPECT_TRUE(token_matches("change-me", "change-me"));
  EXPECT_FALSE(token_matches("change-me", "change-m"));
  EXPECT_FALSE(token_matches("change-me", "change-me!"));
  EXPECT_FALSE(token_matches("change-me", "Change-me"));
  EXPECT_FALSE(token_matches("change-me", ""));
  EXPECT_FALSE(token_matches("", ""));
}

TEST(ControlSocket, StartStopStatusRoundTrip) {
  const std::string path = test::scratch("ctl") + "capture.sock";
  FakeState state;
  ControlServer server(path, state.handlers());
  auto answer = Json::parse(control_request(path, "start"));
  EXPECT_TRUE(answer["ok"]);
  EXPECT_TRUE(answer["status"]["recording"]);
  answer = Json::parse(control_request(path, "status"));
  EXPECT_TRUE(answer["status"]["recording"]);
  answer = Json::parse(control_request(path, "stop"));
  EXPECT_FALSE(answer["status"]["recording"]);
  state.refuse = "disk full: 3 bytes free";
  answer = Json::parse(control_request(path, "start"));
  EXPECT_FALSE(answer["ok"]);
  EXPECT_EQ(answer["error"], "disk full: 3 bytes free");
  answer = Json::parse(control_request(path, "reboot"));
  EXPECT_FALSE(answer["ok"]);
  EXPECT_THROW(ControlServer(path, state.handlers()), Error);  // one daemon per socket
}

TEST(ControlSocket, StaleSocketFileIsReplacedAndNoDaemonIsAClearError) {
  const std::string path = test::scratch("ctl_stale") + "capture.sock";
  EXPECT_THROW(control_request(path, "status"), Error);
  FakeState state;
  { ControlServer first(path, state.handlers()); }
  test::write_text(path, "");  // what a killed daemon leaves
  ControlServer second(path, state.handlers());
  EXPECT_TRUE(Json::parse(control_request(path, "status"))["ok"]);
}

class HttpApiTest : public testing::Test {
 protected:
  void SetUp() override {
    web_ = test::scratch("web");
    test::write_text(web_ + "index.html", "<html>hisc</html>");
    test::write_text(test::scratch("secret") + "secret.txt", "no");
    HttpConfig c;
    c.bind = "127.0.0.1";
    c.port = 0;
    c.pairing_token = "t0ken";
    c.max_request_bytes = 1024;
    // Port 0 is taken to mean "no API" by the daemon; here a free port is found by trying.
    for (int port = 18600; port < 18700 && !api_; ++port) {
      c.port = port;
      try {
        api_ = std::make_unique<HttpApi>(c, web_, state_.handlers());
      } catch (const Error&) {
      }
    }
    ASSERT_TRUE(api_);
    client_ = std::make_unique<httplib::Client>("127.0.0.1", api_->port());
  }
  httplib::Result post(const std::string& path, const std::string& token, const std::string& body = "") {
    httplib::Headers h;
    if (!token.empty()) h.emplace("X-Hisc-Token", token);
    return client_->Post(path.c_str(), h, body, "application/json");
  }
  FakeState state_;
  std::string web_;
  std::unique_ptr<HttpApi> api_;
  std::unique_ptr<httplib::Client> client_;
};

TEST_F(HttpApiTest, StartAndStopNeedTheToken) {
  auto r = post("/api/start", "");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_TRUE(Json::parse(r->body).contains("error"));
  r = post("/api/start", "wrong");
  EXPECT_EQ(r->status, 403);
  EXPECT_FALSE(state_.recording);
  r = post("/api/start", "t0ken");
  EXPECT_EQ(r->status, 200);
  EXPECT_TRUE(Json::parse(r->body)["recording"]);
  EXPECT_TRUE(state_.recording);
  r = client_->Get("/api/status");
  EXPECT_EQ(r->status, 200);
  EXPECT_TRUE(Json::parse(r->body)["recording"]);
  EXPECT_EQ(post("/api/stop", "bad")->status, 403);
  EXPECT_TRUE(state_.recording);
  EXPECT_EQ(post("/api/stop", "t0ken")->status, 200);
  EXPECT_FALSE(state_.recording);
  state_.refuse = "disk full: 0 bytes free";
  r = post("/api/start", "t0ken");
  EXPECT_EQ(r->status, 409);
  EXPECT_EQ(Json::parse(r->body)["error"], "disk full: 0 bytes free");
}

TEST_F(HttpApiTest, RequestsOverTheLimitAreRefused) {
  const auto r = post("/api/start", "t0ken", std::string(4096, 'x'));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_FALSE(state_.recording);
}

TEST_F(HttpApiTest, ServesThePageFolderAndNothingOutsideIt) {
  auto r = client_->Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->body, "<html>hisc</html>");
  r = client_->Get("/index.html");
  EXPECT_EQ(r->status, 200);
  r = client_->Get("/../secret/secret.txt");
  ASSERT_TRUE(r);
  EXPECT_NE(r->status, 200);
  EXPECT_NE(r->body, "no");
  r = client_->Get("/%2e%2e/secret/secret.txt");
  EXPECT_NE(r->status, 200);
  EXPECT_EQ(client_->Get("/missing.html")->status, 404);
}

}  // namespace
}  // namespace hisc::capture
