// The report in a real browser: headless Chromium screenshots each figure
// alone and prints the page to PDF, so "the page shows a picture" is checked
// on pixels, not on markup. Skipped when `chromium` is not on PATH.
#include <gtest/gtest.h>
#include <png.h>
#include <stdlib.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "chromium.h"
#include "evidence/claim_payload.h"
#include "evidence/report_html.h"
#include "test_payloads.h"

namespace pointmark::evidence {
namespace {

using nlohmann::json;

bool WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
  return static_cast<bool>(out);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;
};

bool DecodePng(const std::string& path, Image* out) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (png_image_begin_read_from_file(&image, path.c_str()) == 0) return false;
  image.format = PNG_FORMAT_RGB;
  out->rgb.resize(PNG_IMAGE_SIZE(image));
  if (png_image_finish_read(&image, nullptr, out->rgb.data(), 0, nullptr) == 0) {
    png_image_free(&image);
    return false;
  }
  out->width = static_cast<int>(image.width);
  out->height = static_cast<int>(image.height);
  return true;
}

struct PixelCounts {
  double non_white = 0;    // fraction of the image
  long reddish = 0;        // strong-evidence red of the ramp, inside the view panels
  long original_grey = 0;  // the original's points, inside the view panels
};

bool Near(const unsigned char* px, int r, int g, int b, int tolerance) {
  return std::abs(px[0] - r) <= tolerance && std::abs(px[1] - g) <= tolerance &&
         std::abs(px[2] - b) <= tolerance;
}

// Colours are counted only on rows crossing the view panels (their background
// #d8dce2), so that the legend's own red and grey swatches do not count.
PixelCounts Count(const Image& image) {
  PixelCounts c;
  long non_white = 0;
  for (int y = 0; y < image.height; ++y) {
    const unsigned char* row = image.rgb.data() + static_cast<size_t>(y) * image.width * 3;
    long panel = 0, reddish = 0, grey = 0;
    for (int x = 0; x < image.width; ++x) {
      const unsigned char* px = row + 3 * x;
      if (px[0] < 245 || px[1] < 245 || px[2] < 245) ++non_white;
      if (Near(px, 0xd8, 0xdc, 0xe2, 2)) ++panel;
      if (px[0] > 150 && px[1] < 110 && px[2] < 110) ++reddish;
      if (Near(px, 0xa9, 0xae, 0xb5, 9)) ++grey;
    }
    if (panel > image.width / 4) {
      c.reddish += reddish;
      c.original_grey += grey;
    }
  }
  c.non_white = static_cast<double>(non_white) / (static_cast<double>(image.width) * image.height);
  return c;
}

class ReportBrowserTest : public ::testing::Test {
 protected:
  void SetUp() override {
    chromium_ = testing::FindOnPath("chromium");
    if (chromium_.empty()) GTEST_SKIP() << "chromium is not on PATH; the browser test needs it";
    std::string pattern = (std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp");
    pattern += "/pointmark-report-XXXXXX";
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override {
    if (!dir_.empty()) (void)std::system(("rm -rf '" + dir_ + "'").c_str());  // best effort
  }

  // Runs headless Chromium on `page` with `action` (--screenshot=... or
  // --print-to-pdf=...), each run with its own profile; true when it exited 0.
  bool RunChromium(const std::string& page, const std::string& action, const std::string& size) {
    const std::string profile = dir_ + "/profile-" + std::to_string(runs_++);
    const bool ok =
        testing::RunChromium(chromium_, page, action, size, profile, dir_ + "/chromium.log");
    if (!ok) std::cerr << "chromium failed: " << ReadFile(dir_ + "/chromium.log") << "\n";
    return ok;
  }

  // The page with everything hidden except the figure `id`, screenshotted.
  Image ShootFigure(const std::string& html, const std::string& name, const std::string& id) {
    std::string isolated = html;
    const size_t head_end = isolated.find("</head>");
    EXPECT_NE(head_end, std::string::npos);
    isolated.insert(head_end, "<style>body > * { display: none !important } #" + id +
                                  " { display: block !important }</style>\n");
    const std::string page = dir_ + "/" + name + "-" + id + ".html";
    const std::string png = dir_ + "/" + name + "-" + id + ".png";
    EXPECT_TRUE(WriteFile(page, isolated));
    EXPECT_TRUE(RunChromium(page, "--screenshot='" + png + "'", "1000,900"));
    Image image;
    EXPECT_TRUE(DecodePng(png, &image)) << png;
    return image;
  }

  std::string chromium_;
  std::string dir_;
  int runs_ = 0;
};

std::string RenderPage(const json& doc) {
  Result<std::string> html = RenderReportHtml(CanonicalJson(doc), test_payloads::TestSignature());
  EXPECT_TRUE(html.ok()) << html.status().ToString();
  return html.ok() ? *html : "";
}

// A figure is drawn when a real share of its screenshot is ink; a heading and a
// sentence alone stay far below (see FigureCheckFailsWhenThereIsNoPicture).
constexpr double kDrawnViews = 0.15, kDrawnChart = 0.03;

TEST_F(ReportBrowserTest, FiguresAreDrawn) {
  const auto start = std::chrono::steady_clock::now();
  for (const bool present : {true, false}) {
    const std::string name = present ? "present" : "absent";
    const std::string html = RenderPage(present ? test_payloads::PresentVerifyPayload()
                                                : test_payloads::AbsentVerifyPayload());
    const Image views = ShootFigure(html, name, "fig-views");
    ASSERT_EQ(views.width, 1000);
    ASSERT_EQ(views.height, 900);
    const PixelCounts v = Count(views);
    std::cout << name << " fig-views: non-white " << v.non_white << ", red " << v.reddish
              << ", original grey " << v.original_grey << "\n";
    EXPECT_GT(v.non_white, kDrawnViews) << name;
    EXPECT_GT(v.original_grey, 150) << name << ": the original's points";
    if (present) {
      EXPECT_GT(v.reddish, 500) << "strong evidence is drawn red";
    } else {
      EXPECT_LT(v.reddish, 50) << "noise-level evidence is not drawn red";
    }
    for (const char* id : {"fig-patches", "fig-null"}) {
      const PixelCounts c = Count(ShootFigure(html, name, id));
      std::cout << name << " " << id << ": non-white " << c.non_white << "\n";
      EXPECT_GT(c.non_white, kDrawnChart) << name << " " << id;
    }
  }
  std::cout << "browser figures took "
            << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()
            << " s\n";
}

TEST_F(ReportBrowserTest, FigureCheckFailsWhenThereIsNoPicture) {
  json doc = test_payloads::PresentVerifyPayload();
  doc["views"] = nullptr;
  const std::string html = RenderPage(doc);
  ASSERT_NE(html.find("No picture is available"), std::string::npos);
  const PixelCounts c = Count(ShootFigure(html, "noviews", "fig-views"));
  std::cout << "no views fig-views: non-white " << c.non_white << "\n";
  EXPECT_GT(c.non_white, 0.0005) << "the heading and the sentence are visible";
  EXPECT_LT(c.non_white, kDrawnViews / 5) << "so an empty figure would fail FiguresAreDrawn";
  EXPECT_EQ(c.reddish, 0);
}

TEST_F(ReportBrowserTest, PrintsToAMultiPagePdf) {
  const std::string html = RenderPage(test_payloads::PresentVerifyPayload());
  const std::string page = dir_ + "/report.html";
  const std::string pdf = dir_ + "/report.pdf";
  ASSERT_TRUE(WriteFile(page, html));
  ASSERT_TRUE(RunChromium(page, "--no-pdf-header-footer --print-to-pdf='" + pdf + "'", "1000,900"));
  const std::string bytes = ReadFile(pdf);
  EXPECT_EQ(bytes.substr(0, 5), "%PDF-");
  EXPECT_GT(bytes.size(), 8000u);
  size_t pages = 0;
  for (const char* marker : {"/Type /Page", "/Type/Page"}) {
    const std::string m = marker;
    for (size_t at = bytes.find(m); at != std::string::npos; at = bytes.find(m, at + 1)) {
      if (at + m.size() < bytes.size() && bytes[at + m.size()] != 's') ++pages;  // not /Pages
    }
  }
  EXPECT_GE(pages, 2u);
}

}  // namespace
}  // namespace pointmark::evidence
