#include "dvs_mujoco/draw.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace dvs::sim {

void writeAnnotatedPng(const std::string& path, const Image& img, const std::vector<Observation>& obs, int camera) {
  if (img.width <= 0 || img.height <= 0) throw std::runtime_error(path + ": empty image");
  cv::Mat rgb(img.height, img.width, CV_8UC3, const_cast<std::uint8_t*>(img.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  for (const Observation& o : obs) {
    if (o.camera != camera) continue;
    const cv::Point2d p(o.u, o.v);  // dataset convention: pixel centres at integers, as OpenCV
    const cv::Scalar colour = o.feature % 4 == 0 ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 200, 0);
    cv::circle(bgr, cv::Point(cvRound(p.x * 4), cvRound(p.y * 4)), 12, colour, 1, cv::LINE_AA, 2);
    cv::putText(bgr, std::to_string(o.feature), cv::Point(cvRound(p.x) + 4, cvRound(p.y) - 4), cv::FONT_HERSHEY_SIMPLEX,
                0.35, cv::Scalar(255, 80, 0), 1, cv::LINE_AA);
  }
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", bgr, png)) throw std::runtime_error(path + ": cannot encode PNG");
  writeFileAtomic(path, std::string(png.begin(), png.end()));
}

}  // namespace dvs::sim
