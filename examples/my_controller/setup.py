from setuptools import setup

setup(
    name="my_controller",
    version="0.1.0",
    packages=["my_controller"],
    data_files=[("share/ament_index/resource_index/packages", ["resource/my_controller"]),
                ("share/my_controller", ["package.xml"])],
    install_requires=["setuptools"],
    entry_points={"console_scripts": ["controller = my_controller.controller:main"]},
)
